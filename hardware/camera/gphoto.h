#pragma once
// libgphoto2 as the camera rig uses it (internal to hardware/camera): the global lock, the
// abilities and port lists, error codes as exceptions, widget values as text. libgphoto2 2.5.30
// (docs/hardware.md "Cameras").
#include <gphoto2/gphoto2.h>

#include <chrono>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "core/util/error.h"

namespace skin::camera::gphoto {

using Clock = std::chrono::steady_clock;

// libltdl (camlib loading), camera init/exit and gp_settings are not thread-safe in 2.5.30
// (docs/hardware.md §1.2): everything that touches them holds this lock.
std::mutex& gphotoLock();

// The abilities and port lists, loaded once (under the lock).
struct Lists {
  CameraAbilitiesList* abilities = nullptr;
  GPPortInfoList* ports = nullptr;
};
Lists& lists();
// A fresh port list (a replugged USB camera has a new path).
void reloadPorts();

std::string gpError(int code);
// Keeps descriptor 0 on /dev/null around libgphoto2's PTP/IP exit (see gphoto.cpp).
void restoreStandardInput();

// A failure of the link rather than of the request: the camera is reconnected after it.
class LinkError : public Error {
 public:
  using Error::Error;
};

// Throws LinkError or skin::Error naming `what` for a libgphoto2 error code. `unspecifiedIsLink`:
// ptp2 reports a lost PTP/IP link while polling events as GP_ERROR, but also ordinary PTP
// refusals (a full card at the trigger): only the event polls count it.
void check(int code, const std::string& what, bool unspecifiedIsLink = false);

double secondsSince(Clock::time_point t0);
std::string serialFromSummary(const std::string& summary);
std::string widgetText(CameraWidget* w);
// Every widget path under `w` ("/main/settings/iso" …).
void collectNames(CameraWidget* w, const std::string& prefix, std::vector<std::string>& out);
// "1/125" and "0.0080s", "f/5.6" and "5.6": the same setting written two ways.
std::optional<double> settingNumber(std::string v);

}  // namespace skin::camera::gphoto
