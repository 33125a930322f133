#include "ui/thumbnail_model.h"

#include <QCoreApplication>
#include <QElapsedTimer>
#include <QFileInfo>
#include <QPointer>
#include <QRunnable>
#include <algorithm>
#include <cmath>

#include "core/io/image_io.h"
#include "ui/map_render.h"

namespace skin::ui {

namespace {

bool isImage(const QString& path) {
  static const QStringList kinds = {"exr", "tif", "tiff", "png", "jpg", "jpeg", "cr2"};
  return kinds.contains(QFileInfo(path).suffix().toLower());
}

}  // namespace

ThumbnailModel::ThumbnailModel(QFileSystemModel* files, QObject* parent)
    : QIdentityProxyModel(parent), files_(files) {
  setSourceModel(files);
  pool_.setMaxThreadCount(1);  // file reading, not computing: one thread is enough
}

ThumbnailModel::~ThumbnailModel() {
  pool_.clear();
  pool_.waitForDone();
}

QImage ThumbnailModel::makeThumbnail(const QString& path) {
  const Image img = readImage(path.toStdString());
  QImage shown;
  const auto cm = std::find(img.channelNames.begin(), img.channelNames.end(), "Cm");
  if (cm != img.channelNames.end()) {  // a map bundle: its melanin map
    const int c = static_cast<int>(cm - img.channelNames.begin());
    std::vector<float> v(img.pixelCount());
    for (std::size_t p = 0; p < v.size(); ++p) v[p] = img.at(p, c);
    shown = renderScalar(v, nullptr, img.width, img.height, autoRange(v, nullptr),
                         findColormap("lagoon"));
  } else {
    // Exposed so that the brightest 1 % saturates: shots of any exposure are recognisable.
    std::vector<float> sample;
    for (std::size_t i = 0; i < img.pixels.size();
         i += std::max<std::size_t>(1, img.pixels.size() / 4096))
      if (std::isfinite(img.pixels[i])) sample.push_back(img.pixels[i]);
    double top = 1;
    if (!sample.empty()) {
      const auto k = sample.begin() + static_cast<std::ptrdiff_t>(sample.size() * 99 / 100);
      std::nth_element(sample.begin(), k, sample.end());
      top = std::max(1e-6, double(*k));
    }
    shown = renderLinearSrgb(img, std::log2(1.0 / top));
  }
  return shown.scaled(kSize, kSize, Qt::KeepAspectRatio, Qt::SmoothTransformation);
}

QVariant ThumbnailModel::data(const QModelIndex& index, int role) const {
  if (role != Qt::DecorationRole || index.column() != 0)
    return QIdentityProxyModel::data(index, role);
  const QString path = files_->filePath(mapToSource(index));
  if (!isImage(path)) return QIdentityProxyModel::data(index, role);
  if (auto it = thumbnails_.find(path); it != thumbnails_.end()) return *it;
  if (!pending_.contains(path)) {
    pending_.insert(path);
    QPointer<ThumbnailModel> self(const_cast<ThumbnailModel*>(this));  // a cache, not a change
    pool_.start(QRunnable::create([self, path] {
      QImage thumb;
      try {
        thumb = makeThumbnail(path);
      } catch (const std::exception&) {
        // Unreadable: the file's ordinary icon stays.
      }
      if (!self) return;
      QMetaObject::invokeMethod(self.data(), [self, path, thumb] {
        if (!self) return;
        ThumbnailModel* model = self.data();
        model->pending_.remove(path);
        if (thumb.isNull()) return;
        model->thumbnails_.insert(path, QPixmap::fromImage(thumb));
        const QModelIndex i = model->mapFromSource(model->files_->index(path));
        if (i.isValid()) emit model->dataChanged(i, i, {Qt::DecorationRole});
      });
    }));
  }
  return QIdentityProxyModel::data(index, role);
}

bool ThumbnailModel::waitForThumbnails(int timeoutMs) {
  QElapsedTimer t;
  t.start();
  while (!pending_.isEmpty() && t.elapsed() < timeoutMs)
    QCoreApplication::processEvents(QEventLoop::AllEvents, 20);
  return pending_.isEmpty();
}

}  // namespace skin::ui
