#include "ui/session.h"

#include <QDateTime>
#include <QDir>
#include <QFileInfo>
#include <QLoggingCategory>

Q_LOGGING_CATEGORY(lcSession, "skinstudio.session")

namespace skin::ui {

Session::Session(QObject* parent) : QObject(parent), rig_(std::make_shared<RigProfile>()) {}

void Session::setFolder(const QString& folder) {
  folder_ = folder;
  qCInfo(lcSession) << "folder" << folder;
  emit folderChanged(folder);
}

void Session::setMaps(std::shared_ptr<const MapBundle> maps, const QString& path) {
  maps_ = std::move(maps);
  mapsPath_ = path;
  qCInfo(lcSession) << "maps" << path;
  emit mapsChanged();
}

void Session::setPhotographs(const Photographs& p) {
  photos_ = p;
  emit photographsChanged();
}

void Session::setRigFile(const QString& path) {
  auto rig = path.isEmpty() ? std::make_shared<RigProfile>()
                            : std::make_shared<RigProfile>(RigProfile::load(path.toStdString()));
  rigFile_ = path;
  {
    std::lock_guard lock(lutMutex_);
    rig_ = std::move(rig);
    luts_.clear();  // conditions depend on the rig
  }
  emit rigChanged();
}

std::shared_ptr<const Lut> Session::lut(const std::string& condition,
                                        const std::array<int, 4>& bins, const JobContext& ctx) {
  std::shared_ptr<const RigProfile> rig;
  {
    std::lock_guard lock(lutMutex_);  // setRigFile swaps rig_ on the UI thread
    rig = rig_;
  }
  const std::string key = condition + "/" + std::to_string(bins[0]) + "x" +
                          std::to_string(bins[1]) + "x" + std::to_string(bins[2]) + "x" +
                          std::to_string(bins[3]) + "/" + rig->hash();
  {
    std::lock_guard lock(lutMutex_);
    if (auto it = luts_.find(key); it != luts_.end()) return it->second;
  }
  LutBuildOptions options;
  options.bins = bins;
  JobContext c = ctx;
  c.stage = "LUT";
  auto built = std::make_shared<const Lut>(cachedLut(
      model_, makeLutCondition(condition, *rig, model_.grid()), options, c,
      [](const std::string& m) { qCInfo(lcSession).noquote() << QString::fromStdString(m); }));
  std::lock_guard lock(lutMutex_);
  return luts_.emplace(key, built).first->second;
}

std::shared_ptr<const PreparedLutSearch> Session::lutSearch(const std::shared_ptr<const Lut>& lut,
                                                            const FitOptions& o,
                                                            const JobContext& ctx) {
  const std::string key =
      std::string(fitModeName(o.mode)) + "/" + std::string(fitMethodName(o.method)) + "/" +
      (o.search == SearchMethod::KdTree ? "kdtree" : "brute") + "/" + std::to_string(o.blueWeight) +
      "/" + std::to_string(o.twoDBetam) + "/" + std::to_string(o.twoDChe);
  {
    std::lock_guard lock(lutMutex_);
    if (lastSearch_.lut == lut && lastSearch_.key == key) return lastSearch_.search;
  }
  auto prepared = cachedLutSearch(*lut, o, ctx, [](const std::string& m) {
    qCInfo(lcSession).noquote() << QString::fromStdString(m);
  });
  std::lock_guard lock(lutMutex_);
  lastSearch_ = {lut, key, prepared};
  return prepared;
}

QString Session::newFileName(const QString& base, const QString& extension) const {
  const QDir dir(folder_.isEmpty() ? QDir::currentPath() : folder_);
  const QString stamp = QDateTime::currentDateTime().toString("yyyyMMdd-HHmmss");
  QString name = QString("%1-%2.%3").arg(base, stamp, extension);
  for (int n = 2; QFileInfo::exists(dir.filePath(name)); ++n)
    name = QString("%1-%2-%3.%4").arg(base, stamp).arg(n).arg(extension);
  return dir.filePath(name);
}

}  // namespace skin::ui
