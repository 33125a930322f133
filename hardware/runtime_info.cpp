#include "hardware/runtime_info.h"

#include <QCoreApplication>
#include <QtGlobal>

namespace skin::hardware {

std::string qtRuntimeVersion() {
  return qVersion();
}

void ensureQtApplication() {
  static int argc = 1;
  static char name[] = "skinstudio";
  static char* argv[] = {name, nullptr};
  if (!QCoreApplication::instance()) static QCoreApplication app(argc, argv);
}

}  // namespace skin::hardware
