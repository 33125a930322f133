#include "core/fit/refine.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>

namespace skin {

// Gauss-Newton with a Levenberg damping on (∛Cm, βm, ∛Ch, Che), bounded to the box, from the LUT
// hit; the Jacobian by central differences on the tabulated model.
SkinParameters refine(const TabulatedSkinModel& fast, const LutCondition& cond,
                      const double* target, const double* weights, int dims, SkinParameters start,
                      int iterations) {
  const auto& c = fast.model().config();
  const double lo[4] = {std::cbrt(c.cm.min), c.betam.min, std::cbrt(c.ch.min), c.che.min};
  const double hi[4] = {std::cbrt(c.cm.max), c.betam.max, std::cbrt(c.ch.max), c.che.max};
  Eigen::Vector4d x(std::cbrt(start.cm), start.betam, std::cbrt(start.ch), start.che);
  std::vector<double> r(fast.model().grid().size());
  std::vector<float> f(cond.features.size());
  auto residual = [&](const Eigen::Vector4d& v) {
    const SkinParameters p{v[0] * v[0] * v[0], v[1], v[2] * v[2] * v[2], v[3]};
    fast.reflectance(p, r);
    cond.evaluate(r, f);
    Eigen::VectorXd e(dims);
    for (int k = 0; k < dims; ++k) e[k] = weights[k] * (f[static_cast<std::size_t>(k)]) - target[k];
    return e;
  };
  Eigen::VectorXd e = residual(x);
  double cost = e.squaredNorm(), lambda = 1e-3;
  for (int it = 0; it < iterations; ++it) {
    Eigen::MatrixXd J(dims, 4);
    for (int a = 0; a < 4; ++a) {
      const double h = 1e-4 * (hi[a] - lo[a]);
      Eigen::Vector4d xp = x, xm = x;
      xp[a] = std::min(hi[a], x[a] + h);
      xm[a] = std::max(lo[a], x[a] - h);
      J.col(a) = (residual(xp) - residual(xm)) / (xp[a] - xm[a]);
    }
    const Eigen::Matrix4d JtJ = J.transpose() * J;
    const Eigen::Vector4d g = J.transpose() * e;
    bool improved = false;
    for (int tries = 0; tries < 6 && !improved; ++tries) {
      Eigen::Matrix4d A = JtJ;
      A.diagonal() += lambda * (JtJ.diagonal().array() + 1e-12).matrix();
      Eigen::Vector4d step = A.ldlt().solve(-g);
      Eigen::Vector4d xn = x + step;
      for (int a = 0; a < 4; ++a) xn[a] = std::clamp(xn[a], lo[a], hi[a]);
      const Eigen::VectorXd en = residual(xn);
      if (en.squaredNorm() < cost) {
        const double previous = cost;
        x = xn;
        e = en;
        cost = en.squaredNorm();
        if (previous - cost < 1e-8 * previous || cost < 1e-14)
          return {x[0] * x[0] * x[0], x[1], x[2] * x[2] * x[2], x[3]};
        lambda = std::max(1e-9, lambda / 3);
        improved = true;
      } else {
        lambda *= 10;
      }
    }
    if (!improved || g.norm() < 1e-10) break;
  }
  return {x[0] * x[0] * x[0], x[1], x[2] * x[2] * x[2], x[3]};
}

}  // namespace skin
