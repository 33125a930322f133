#pragma once
// What the workspaces share: the open folder, the maps on show (and the file they came from),
// the photographs a fit used, the rig profile, and LUTs kept in memory once loaded or built.
#include <QObject>
#include <QString>
#include <map>
#include <memory>
#include <mutex>

#include "core/fit/fit.h"
#include "core/io/image_io.h"
#include "core/io/map_bundle.h"
#include "core/jobs/job.h"
#include "core/lut/lut.h"
#include "core/rig/rig_profile.h"
#include "core/skin/skin_model.h"

namespace skin::ui {

struct Photographs {
  QString broadband, blueMix;  // blueMix empty: broadband-only
  QString mask;                // optional: pixels < 0.5 are not fitted
  InputEncoding encoding = InputEncoding::Linear;
  double whiteLevel = 1;
};

class Session : public QObject {
  Q_OBJECT
 public:
  explicit Session(QObject* parent = nullptr);

  QString folder() const { return folder_; }
  void setFolder(const QString& folder);

  std::shared_ptr<const MapBundle> maps() const { return maps_; }
  QString mapsPath() const { return mapsPath_; }
  void setMaps(std::shared_ptr<const MapBundle> maps, const QString& path);

  const Photographs& photographs() const { return photos_; }
  void setPhotographs(const Photographs& p);

  // The rig profile file ("" = the shipped default); throws skin::Error naming a bad file.
  void setRigFile(const QString& path);
  QString rigFile() const { return rigFile_; }
  std::shared_ptr<const RigProfile> rig() const {
    std::lock_guard lock(lutMutex_);
    return rig_;
  }
  const SkinModel& model() const { return model_; }

  // The LUT for a condition and size: from memory, the user's LUT cache, or built (slow; call
  // from a job). Thread-safe.
  std::shared_ptr<const Lut> lut(const std::string& condition, const std::array<int, 4>& bins,
                                 const JobContext& ctx);
  // The search of a fit with these options over that LUT: the last one prepared, if it was for
  // the same LUT and options (a queue of views fitted alike prepares it once), or a new one from
  // the LUT cache folder (cachedLutSearch), which replaces it. Thread-safe.
  std::shared_ptr<const PreparedLutSearch> lutSearch(const std::shared_ptr<const Lut>& lut,
                                                     const FitOptions& options,
                                                     const JobContext& ctx);

  // A new file name in the folder that does not exist yet: base-YYYYMMDD-HHMMSS[-N].ext.
  QString newFileName(const QString& base, const QString& extension) const;

 signals:
  void folderChanged(const QString& folder);
  void mapsChanged();
  void photographsChanged();
  void rigChanged();

 private:
  QString folder_;
  std::shared_ptr<const MapBundle> maps_;
  QString mapsPath_;
  Photographs photos_;
  QString rigFile_;
  std::shared_ptr<const RigProfile> rig_;
  SkinModel model_;
  mutable std::mutex lutMutex_;  // guards rig_ and luts_
  std::map<std::string, std::shared_ptr<const Lut>> luts_;
  struct LastSearch {
    std::shared_ptr<const Lut> lut;
    std::string key;  // the options it was prepared for
    std::shared_ptr<const PreparedLutSearch> search;
  } lastSearch_;  // guarded by lutMutex_
};

}  // namespace skin::ui
