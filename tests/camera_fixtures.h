#pragma once
// The emulated rig the camera and capture tests share: small frames and a coarse render LUT keep
// nine renders cheap (the rig code does not care about the size), and short watchdogs.
#include <QtGlobal>
#include <string>

#include "hardware/camera/camera_rig.h"
#include "hardware/camera/emulator_rig.h"

namespace skin::test {

inline camera::EmulatorRigSpec smallEmulatorRig(int count, bool canon = true, bool led = false) {
  camera::EmulatorRigSpec spec;
  spec.count = count;
  spec.canon = canon;
  spec.scene = camera::defaultEmulatorScene();
  spec.scene.subject.width = 180;
  spec.scene.subject.height = 120;
  spec.scene.renderLutBins = {16, 4, 16, 2};
  spec.led = led;
  spec.log = [](const std::string& s) { qInfo("emulator: %s", s.c_str()); };
  return spec;
}

inline camera::RigOptions quickRigOptions() {
  camera::RigOptions o;
  o.log = [](const std::string& s) { qInfo("rig: %s", s.c_str()); };
  o.callTimeoutS = 8;
  o.fileTimeoutS = 6;
  return o;
}

}  // namespace skin::test
