#include "core/fit/interp_refine.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>

#include "core/util/error.h"

namespace skin {

InterpolatedLut::InterpolatedLut(const Lut& lut, int dims, const std::array<double, 4>& weights,
                                 Interpolation order)
    : lut_(lut), dims_(dims), weights_(weights) {
  if (dims < 1 || dims > 4 || static_cast<std::size_t>(dims) > lut.featureCount())
    fail("interpolated LUT: ", dims, " features asked of a LUT with ", lut.featureCount());
  axis_ = {&lut.axes.cubeRootCm, &lut.axes.betam, &lut.axes.cubeRootCh, &lut.axes.che};
  const auto sizes = lut.axes.sizes();
  std::size_t stride = 1;
  for (int a = 3; a >= 0; --a) {
    const auto k = static_cast<std::size_t>(a);
    const std::vector<double>& v = *axis_[k];
    if (v.empty()) fail("interpolated LUT: axis ", a, " is empty");
    n_[k] = sizes[k];
    stride_[k] = stride;
    stride *= sizes[k];
    lo_[k] = v.front();
    hi_[k] = v.back();
    step_[k] = v.size() > 1 ? (hi_[k] - lo_[k]) / static_cast<double>(v.size() - 1) : 1.0;
    // Uniform axes (LutAxes::uniform) are located by one division, others by bisection.
    // Cubic along the coarse axes (βm, Che: 10 and 4 bins by default), whose multilinear
    // interpolation error would dominate; the cube-root axes are fine enough to stay linear.
    cubic_[k] = order == Interpolation::Cubic && (a == 1 || a == 3) && v.size() > 2;
    uniform_[k] = true;
    for (std::size_t i = 0; i < v.size(); ++i)
      if (std::abs(v[i] - (lo_[k] + step_[k] * static_cast<double>(i))) > 1e-9 * step_[k])
        uniform_[k] = false;
  }
}

Interpolation parseInterpolation(std::string_view s) {
  if (s == "linear") return Interpolation::Linear;
  if (s == "cubic") return Interpolation::Cubic;
  fail("interpolation '", s, "': expected linear or cubic");
}

std::string_view interpolationName(Interpolation i) {
  return i == Interpolation::Linear ? "linear" : "cubic";
}

std::array<double, 4> InterpolatedLut::coordinates(const SkinParameters& p) {
  return {std::cbrt(p.cm), p.betam, std::cbrt(p.ch), p.che};
}

SkinParameters InterpolatedLut::parameters(const std::array<double, 4>& x) {
  return {x[0] * x[0] * x[0], x[1], x[2] * x[2] * x[2], x[3]};
}

void InterpolatedLut::locate(int a, double x, std::size_t& cell, double& t) const {
  const auto k = static_cast<std::size_t>(a);
  const std::vector<double>& v = *axis_[k];
  if (n_[k] == 1) {
    cell = 0;
    t = 0;
    return;
  }
  x = std::clamp(x, lo_[k], hi_[k]);
  if (uniform_[k]) {
    const double u = (x - lo_[k]) / step_[k];
    cell = std::min(n_[k] - 2, static_cast<std::size_t>(std::max(0.0, std::floor(u))));
    t = std::clamp(u - static_cast<double>(cell), 0.0, 1.0);
    return;
  }
  const auto it = std::upper_bound(v.begin(), v.end(), x);
  cell = std::min(n_[k] - 2,
                  static_cast<std::size_t>(std::max<std::ptrdiff_t>(0, (it - v.begin()) - 1)));
  t = std::clamp((x - v[cell]) / (v[cell + 1] - v[cell]), 0.0, 1.0);
}

namespace {

// Up to four entries along one axis with their interpolation weights and the weights' derivatives
// in the axis coordinate.
struct Taps {
  int count = 0;
  std::size_t offset[4]{};
  double w[4]{}, dw[4]{};
  void add(std::size_t o, double weight, double derivative) {
    for (int j = 0; j < count; ++j)
      if (offset[j] == o) {
        w[j] += weight;
        dw[j] += derivative;
        return;
      }
    offset[count] = o;
    w[count] = weight;
    dw[count] = derivative;
    ++count;
  }
};

// Catmull-Rom through the cell's four neighbours; a neighbour beyond an end is extrapolated
// linearly from the last two (p₋₁ = 2p₀ − p₁), which keeps the curve exact on linear data.
void catmullRom(Taps& taps, std::size_t cell, std::size_t n, double t, double slope,
                std::size_t stride) {
  const double t2 = t * t, t3 = t2 * t;
  const double w[4] = {(-t3 + 2 * t2 - t) / 2, (3 * t3 - 5 * t2 + 2) / 2,
                       (-3 * t3 + 4 * t2 + t) / 2, (t3 - t2) / 2};
  const double d[4] = {(-3 * t2 + 4 * t - 1) / 2, (9 * t2 - 10 * t) / 2, (-9 * t2 + 8 * t + 1) / 2,
                       (3 * t2 - 2 * t) / 2};
  for (int j = 0; j < 4; ++j) {
    const auto i = static_cast<std::ptrdiff_t>(cell) + j - 1;
    const double wj = w[j], dj = d[j] * slope;
    if (i < 0) {  // p₋₁ = 2p₀ − p₁
      taps.add(0, 2 * wj, 2 * dj);
      taps.add(stride, -wj, -dj);
    } else if (i >= static_cast<std::ptrdiff_t>(n)) {  // pₙ = 2pₙ₋₁ − pₙ₋₂
      taps.add((n - 1) * stride, 2 * wj, 2 * dj);
      taps.add((n - 2) * stride, -wj, -dj);
    } else {
      taps.add(static_cast<std::size_t>(i) * stride, wj, dj);
    }
  }
}

}  // namespace

void InterpolatedLut::evaluate(const std::array<double, 4>& x, double* f, double* jacobian) const {
  Taps taps[4];
  for (int a = 0; a < 4; ++a) {
    const auto k = static_cast<std::size_t>(a);
    std::size_t cell = 0;
    double t = 0;
    locate(a, x[k], cell, t);
    if (n_[k] == 1) {
      taps[a].add(0, 1, 0);
      continue;
    }
    const double slope =
        uniform_[k] ? 1.0 / step_[k] : 1.0 / ((*axis_[k])[cell + 1] - (*axis_[k])[cell]);
    if (cubic_[k]) {
      catmullRom(taps[a], cell, n_[k], t, slope, stride_[k]);
    } else {
      taps[a].add(cell * stride_[k], 1 - t, -slope);
      taps[a].add((cell + 1) * stride_[k], t, slope);
    }
  }
  const std::size_t dims = static_cast<std::size_t>(dims_), featureCount = lut_.featureCount();
  double value[4] = {0, 0, 0, 0}, grad[4][4] = {};
  const float* features = lut_.features.data();
  for (int i0 = 0; i0 < taps[0].count; ++i0)
    for (int i1 = 0; i1 < taps[1].count; ++i1) {
      const double w01 = taps[0].w[i0] * taps[1].w[i1];
      const double d0 = taps[0].dw[i0] * taps[1].w[i1], d1 = taps[0].w[i0] * taps[1].dw[i1];
      const std::size_t o01 = taps[0].offset[i0] + taps[1].offset[i1];
      for (int i2 = 0; i2 < taps[2].count; ++i2)
        for (int i3 = 0; i3 < taps[3].count; ++i3) {
          const double w23 = taps[2].w[i2] * taps[3].w[i3];
          const double weight = w01 * w23;
          const double partial[4] = {d0 * w23, d1 * w23, w01 * taps[2].dw[i2] * taps[3].w[i3],
                                     w01 * taps[2].w[i2] * taps[3].dw[i3]};
          const float* e =
              features + (o01 + taps[2].offset[i2] + taps[3].offset[i3]) * featureCount;
          for (std::size_t k = 0; k < dims; ++k) {
            const double v = e[k];
            value[k] += weight * v;
            for (int a = 0; a < 4; ++a) grad[k][a] += partial[a] * v;
          }
        }
    }
  for (std::size_t k = 0; k < dims; ++k) {
    f[k] = weights_[k] * value[k];
    if (jacobian)
      for (int a = 0; a < 4; ++a)
        jacobian[k * 4 + static_cast<std::size_t>(a)] = weights_[k] * grad[k][a];
  }
}

namespace {

double squaredDistance(const double* f, const double* target, int dims) {
  double s = 0;
  for (int k = 0; k < dims; ++k) s += (f[k] - target[k]) * (f[k] - target[k]);
  return s;
}

}  // namespace

InterpRefinement refineOnInterpolated(const InterpolatedLut& model, const double* target,
                                      const SkinParameters& start, int iterations,
                                      std::array<bool, 4> refined) {
  const int dims = model.dims();
  const auto& lo = model.lower();
  const auto& hi = model.upper();
  std::array<double, 4> x = InterpolatedLut::coordinates(start);
  for (int a = 0; a < 4; ++a) {
    const auto k = static_cast<std::size_t>(a);
    x[k] = std::clamp(x[k], lo[k], hi[k]);
    refined[k] = refined[k] && model.varies(a);
  }
  double f[4], J[16], fn[4], Jn[16];
  model.evaluate(x, f, J);
  double cost = squaredDistance(f, target, dims);
  double lambda = 1e-3;
  InterpRefinement out;
  for (int it = 0; it < iterations && cost > 1e-16; ++it) {
    Eigen::Matrix4d JtJ = Eigen::Matrix4d::Zero();
    Eigen::Vector4d g = Eigen::Vector4d::Zero();
    for (int k = 0; k < dims; ++k) {
      const Eigen::Map<const Eigen::RowVector4d> row(J + 4 * k);
      JtJ += row.transpose() * row;
      g += row.transpose() * (f[k] - target[k]);
    }
    // Held: not refined, or on a wall with the descent direction (−g) pointing out of the box.
    bool held[4];
    for (int a = 0; a < 4; ++a) {
      const auto k = static_cast<std::size_t>(a);
      held[a] = !refined[k] || (x[k] <= lo[k] && g[a] > 0) || (x[k] >= hi[k] && g[a] < 0);
      if (held[a]) {
        JtJ.row(a).setZero();
        JtJ.col(a).setZero();
        g[a] = 0;
      }
    }
    if (g.squaredNorm() < 1e-24) break;
    bool accepted = false;
    double previous = cost;
    for (int tries = 0; tries < 8 && !accepted; ++tries) {
      Eigen::Matrix4d A = JtJ;
      for (int a = 0; a < 4; ++a) A(a, a) = held[a] ? 1.0 : A(a, a) * (1 + lambda) + 1e-12;
      const Eigen::Vector4d step = A.ldlt().solve(-g);
      std::array<double, 4> xn = x;
      for (int a = 0; a < 4; ++a) {
        const auto k = static_cast<std::size_t>(a);
        if (!held[a]) xn[k] = std::clamp(x[k] + step[a], lo[k], hi[k]);
      }
      model.evaluate(xn, fn, Jn);
      const double costNew = squaredDistance(fn, target, dims);
      if (costNew < cost) {
        x = xn;
        std::copy(fn, fn + 4, f);
        std::copy(Jn, Jn + 16, J);
        cost = costNew;
        lambda = std::max(1e-9, lambda / 4);
        accepted = true;
      } else {
        lambda *= 8;
      }
    }
    out.iterations = it + 1;
    if (!accepted || previous - cost <= 1e-10 * previous) break;
  }
  out.parameters = InterpolatedLut::parameters(x);
  out.cost = cost;
  return out;
}

}  // namespace skin
