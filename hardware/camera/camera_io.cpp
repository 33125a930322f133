#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <climits>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>

#include "core/util/atomic_file.h"
#include "core/util/parse.h"
#include "core/util/sha256.h"
#include "hardware/camera/camera_worker.h"

// The worker's calls on its camera: settings, events, the shot's files, downloads, live view.
namespace skin::camera {

using namespace gphoto;

std::string CameraRig::Worker::getSetting(const std::string& key) {
  requireOpen();
  CameraWidget* w = nullptr;
  check(gp_camera_get_single_config(camera_, key.c_str(), &w, context_),
        label(concat("setting '", key, "'")));
  std::string v = widgetText(w);
  gp_widget_free(w);
  return v;
}

void CameraRig::Worker::putSetting(const std::string& key, const std::string& value) {
  requireOpen();
  CameraWidget* w = nullptr;
  check(gp_camera_get_single_config(camera_, key.c_str(), &w, context_),
        label(concat("setting '", key, "'")));
  CameraWidgetType type;
  gp_widget_get_type(w, &type);
  int r = GP_OK;
  try {
    switch (type) {
      case GP_WIDGET_TEXT:
      case GP_WIDGET_RADIO:
      case GP_WIDGET_MENU: {
        if (type != GP_WIDGET_TEXT) {
          bool listed = false;
          std::string choices;
          for (int i = 0; i < gp_widget_count_choices(w); ++i) {
            const char* c = nullptr;
            gp_widget_get_choice(w, i, &c);
            listed = listed || (c && value == c);
            choices += concat(i ? ", " : "", c ? c : "");
          }
          if (!listed)
            fail(label(concat("setting '", key, "'")), ": '", value, "' is not one of ", choices);
        }
        r = gp_widget_set_value(w, value.c_str());
        break;
      }
      case GP_WIDGET_TOGGLE:
      case GP_WIDGET_DATE: {
        const std::string what = label(concat("setting '", key, "'"));
        const double d = parseNumber(value, what);
        if (d != std::trunc(d) || d < INT_MIN || d > INT_MAX)
          fail(what, ": '", value, "' is not a whole number");
        int v = static_cast<int>(d);
        r = gp_widget_set_value(w, &v);
        break;
      }
      case GP_WIDGET_RANGE: {
        float v = static_cast<float>(parseNumber(value, label(concat("setting '", key, "'"))));
        r = gp_widget_set_value(w, &v);
        break;
      }
      default:
        fail(label(concat("setting '", key, "'")), ": not a value widget");
    }
  } catch (...) {
    gp_widget_free(w);
    throw;
  }
  if (r >= GP_OK) {
    // capturetarget writes the process-global gp_settings file (§1.4): under the lock.
    std::unique_lock global(gphotoLock(), std::defer_lock);
    if (key == "capturetarget") global.lock();
    r = gp_camera_set_single_config(camera_, key.c_str(), w, context_);
  }
  gp_widget_free(w);
  check(r, label(concat("setting '", key, "' to '", value, "'")));
}

std::vector<std::string> CameraRig::Worker::listSettings() {
  requireOpen();
  CameraWidget* root = nullptr;
  check(gp_camera_get_config(camera_, &root, context_), label("config"));
  std::vector<std::string> out;
  collectNames(root, "", out);
  gp_widget_free(root);
  return out;
}

void CameraRig::Worker::drainEvents() {
  requireOpen();
  for (int i = 0; i < 50; ++i) {
    CameraEventType type;
    void* data = nullptr;
    check(gp_camera_wait_for_event(camera_, 10, &type, &data, context_), label("events"), true);
    std::free(data);
    if (type == GP_EVENT_TIMEOUT) return;
  }
}

void CameraRig::Worker::trigger() {
  requireOpen();
  check(gp_camera_trigger_capture(camera_, context_), label("trigger"));
}

std::vector<CameraFilePath> CameraRig::Worker::waitForFiles(int count, double timeoutS) {
  requireOpen();
  std::vector<CameraFilePath> files;
  const auto t0 = Clock::now();
  while (static_cast<int>(files.size()) < count) {
    if (secondsSince(t0) > timeoutS)
      fail(label("waiting for files"), ": ", files.size(), " of ", count, " arrived within ",
           timeoutS, " s");
    if (cancel_) throw Cancelled();
    CameraEventType type;
    void* data = nullptr;
    check(gp_camera_wait_for_event(camera_, 100, &type, &data, context_), label("events"), true);
    if (type == GP_EVENT_FILE_ADDED && data) files.push_back(*static_cast<CameraFilePath*>(data));
    std::free(data);
  }
  return files;
}

DownloadedFile CameraRig::Worker::download(const CameraFilePath& file,
                                           const std::filesystem::path& target, bool keep,
                                           const std::function<void(std::size_t)>& progress) {
  requireOpen();
  const auto t0 = Clock::now();
  const std::string folder = file.folder, name = file.name;
  DownloadedFile out;
  out.cameraPath = folder + (folder.size() > 1 ? "/" : "") + name;
  out.path = target;
  std::error_code ec;
  if (std::filesystem::exists(target, ec))
    fail(target.string(), ": exists (captures are never overwritten)");
  const std::filesystem::path tmp = temporarySiblingPath(target);
  Sha256 hash;
  try {
    std::ofstream f(tmp, std::ios::binary);
    if (!f) fail(target.string(), ": cannot create a temporary file");
    if (folder.rfind("/store_", 0) == 0) {
      // On the card: chunked reads, progress and cancel between chunks (§1.3).
      CameraFileInfo info;
      check(gp_camera_file_get_info(camera_, folder.c_str(), name.c_str(), &info, context_),
            label(concat("file info ", out.cameraPath)));
      const std::uint64_t size = (info.file.fields & GP_FILE_INFO_SIZE) ? info.file.size : 0;
      std::vector<char> buffer(options_.chunkBytes);
      std::uint64_t offset = 0;
      for (;;) {
        if (cancel_) throw Cancelled();
        std::uint64_t n = buffer.size();
        check(gp_camera_file_read(camera_, folder.c_str(), name.c_str(), GP_FILE_TYPE_NORMAL,
                                  offset, buffer.data(), &n, context_),
              label(concat("reading ", out.cameraPath, " at ", offset)));
        if (n == 0) break;
        f.write(buffer.data(), static_cast<std::streamsize>(n));
        hash.update(buffer.data(), n);
        offset += n;
        if (progress) progress(n);
        if (size > 0 && offset >= size) break;
      }
      if (size > 0 && offset != size)
        fail(label(concat("download ", out.cameraPath)), ": ", offset, " of ", size, " bytes");
      out.bytes = offset;
    } else {
      // Canon capture to the PC (SDRAM): libgphoto2 already fetched it into its cache.
      CameraFile* cf = nullptr;
      gp_file_new(&cf);
      const int r = gp_camera_file_get(camera_, folder.c_str(), name.c_str(), GP_FILE_TYPE_NORMAL,
                                       cf, context_);
      if (r < GP_OK) {
        gp_file_unref(cf);
        check(r, label(concat("download ", out.cameraPath)));
      }
      const char* data = nullptr;
      unsigned long size = 0;
      gp_file_get_data_and_size(cf, &data, &size);
      f.write(data, static_cast<std::streamsize>(size));
      hash.update(data, size);
      out.bytes = size;
      if (progress) progress(size);
      gp_file_unref(cf);
    }
    f.flush();
    if (!f) fail(target.string(), ": write failed");
    f.close();
    // On the disk before it has its name; the name never replaces an existing file.
    if (const int fd = ::open(tmp.c_str(), O_RDONLY | O_CLOEXEC); fd >= 0) {
      ::fsync(fd);
      ::close(fd);
    }
    if (::renameat2(AT_FDCWD, tmp.c_str(), AT_FDCWD, target.c_str(), RENAME_NOREPLACE) != 0)
      fail(target.string(), ": ",
           errno == EEXIST ? "exists (captures are never overwritten)" : std::strerror(errno));
  } catch (...) {
    std::filesystem::remove(tmp, ec);
    throw;
  }
  out.sha256 = hash.hexDigest();
  out.seconds = secondsSince(t0);
  // The file is safe on disk: a failed delete from the card is only a warning.
  if (!keep && folder.rfind("/store_", 0) == 0) {
    const int r = gp_camera_file_delete(camera_, folder.c_str(), name.c_str(), context_);
    if (r < GP_OK)
      note(label(concat("could not delete ", out.cameraPath, " from the card: ", gpError(r))));
  }
  return out;
}

std::string CameraRig::Worker::preview() {
  requireOpen();
  CameraFile* cf = nullptr;
  gp_file_new(&cf);
  const int r = gp_camera_capture_preview(camera_, cf, context_);
  if (r < GP_OK) {
    gp_file_unref(cf);
    check(r, label("live view"));
  }
  const char* data = nullptr;
  unsigned long size = 0;
  gp_file_get_data_and_size(cf, &data, &size);
  std::string bytes(data, size);
  gp_file_unref(cf);
  return bytes;
}

}  // namespace skin::camera
