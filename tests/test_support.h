#pragma once
// Helpers shared by the Qt Test executables: tolerance checks with readable messages and a way
// to capture skin::Error messages.
#include <QByteArray>
#include <QString>
#include <QTest>
#include <cmath>
#include <limits>
#include <utility>

#include "core/color/conversions.h"
#include "core/util/error.h"

// QVERIFY2 inside a helper only leaves the helper; CHECKED also leaves the calling test function
// so that one failure is reported once and not followed by a cascade.
#define CHECKED(...)                        \
  do {                                      \
    __VA_ARGS__;                            \
    if (QTest::currentTestFailed()) return; \
  } while (false)

namespace skin::test {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

inline QByteArray num(double v) {
  return QByteArray::number(v, 'g', 17);
}
inline QByteArray str(const Vec3& v) {
  return "(" + num(v[0]) + ", " + num(v[1]) + ", " + num(v[2]) + ")";
}
inline QByteArray str(const Mat3& m) {
  QByteArray s = "[";
  for (int r = 0; r < 3; ++r) {
    s += r == 0 ? "[" : ", [";
    for (int c = 0; c < 3; ++c) s += (c == 0 ? "" : ", ") + num(m(r, c));
    s += "]";
  }
  return s + "]";
}

// |actual - expected| <= tol (a NaN actual fails).
inline void near(double actual, double expected, double tol, const char* what) {
  const double diff = std::abs(actual - expected);
  if (diff <= tol) return;
  const QByteArray msg = QByteArray(what) + ": actual " + num(actual) + ", expected " +
                         num(expected) + ", |diff| " + num(diff) + " > tol " + num(tol);
  QVERIFY2(false, msg.constData());
}

// Entry-wise absolute tolerance for vectors and matrices.
template <class M>
void nearAll(const M& actual, const M& expected, double tol, const char* what) {
  const double diff = (actual - expected).cwiseAbs().maxCoeff();
  if (diff <= tol) return;
  const QByteArray msg = QByteArray(what) + ": actual " + str(actual) + ", expected " +
                         str(expected) + ", max |diff| " + num(diff) + " > tol " + num(tol);
  QVERIFY2(false, msg.constData());
}

// Max-norm relative tolerance: |actual - expected|_inf <= rel * |expected|_inf.
inline void nearVecRel(const Vec3& actual, const Vec3& expected, double rel, const char* what) {
  nearAll(actual, expected, rel * expected.cwiseAbs().maxCoeff(), what);
}

// Runs fn and returns the message of the skin::Error it threw (empty if none was thrown).
template <class F>
QString errorOf(F&& fn) {
  try {
    fn();
  } catch (const Error& e) {
    return QString::fromStdString(e.what());
  }
  return {};
}

template <class F>
bool throws(F&& fn) {
  return !errorOf(std::forward<F>(fn)).isEmpty();
}

}  // namespace skin::test
