#pragma once
// The session folder's files with thumbnails: images are read and shrunk on a background thread
// the first time a view asks for them (only the visible rows ask), map bundles show their Cm map.
#include <QFileSystemModel>
#include <QHash>
#include <QIdentityProxyModel>
#include <QPixmap>
#include <QSet>
#include <QThreadPool>

namespace skin::ui {

class ThumbnailModel : public QIdentityProxyModel {
  Q_OBJECT
 public:
  explicit ThumbnailModel(QFileSystemModel* files, QObject* parent = nullptr);
  ~ThumbnailModel() override;
  QVariant data(const QModelIndex& index, int role) const override;
  bool hasThumbnail(const QString& path) const { return thumbnails_.contains(path); }
  bool waitForThumbnails(int timeoutMs);  // for tests: until no thumbnail is being made

  static constexpr int kSize = 48;
  // A kSize-pixel thumbnail of an image or map bundle (runs on any thread).
  static QImage makeThumbnail(const QString& path);

 private:
  QFileSystemModel* files_;
  mutable QHash<QString, QPixmap> thumbnails_;
  mutable QSet<QString> pending_;
  mutable QThreadPool pool_;
};

}  // namespace skin::ui
