#include "core/calib/calibration.h"

#include <Eigen/Cholesky>
#include <Eigen/QR>
#include <chrono>
#include <cmath>
#include <ctime>
#include <limits>

#include "core/color/colorimetry.h"
#include "core/spectral/registry.h"
#include "core/util/error.h"
#include "core/util/sha256.h"

namespace skin {

Eigen::MatrixXd chartReflectances(const WavelengthGrid& grid) {
  const auto patches = resampleAll(loadBuiltin("colorchecker-ohta"), grid);
  if (patches.size() != 24) fail("the ColorChecker table has ", patches.size(), " patches, not 24");
  Eigen::MatrixXd R(24, static_cast<Eigen::Index>(grid.size()));
  for (std::size_t j = 0; j < 24; ++j)
    for (std::size_t i = 0; i < grid.size(); ++i)
      R(static_cast<Eigen::Index>(j), static_cast<Eigen::Index>(i)) = patches[j].values[i];
  return R;
}

Eigen::Matrix<double, 3, Eigen::Dynamic> cameraSensitivities(const CameraModel& camera) {
  Eigen::Matrix<double, 3, Eigen::Dynamic> C(3, static_cast<Eigen::Index>(camera.grid.size()));
  for (int c = 0; c < 3; ++c)
    for (std::size_t i = 0; i < camera.grid.size(); ++i)
      C(c, static_cast<Eigen::Index>(i)) = camera.css[c][i];
  return C;
}

Eigen::Matrix<double, 3, Eigen::Dynamic> colourMatching(const WavelengthGrid& grid) {
  const Observer obs = loadObserver("2", grid);
  Eigen::Matrix<double, 3, Eigen::Dynamic> M(3, static_cast<Eigen::Index>(grid.size()));
  for (std::size_t i = 0; i < grid.size(); ++i)
    M.col(static_cast<Eigen::Index>(i)) << obs.x[i], obs.y[i], obs.z[i];
  return M;
}

Eigen::VectorXd lawsonHansonNnls(const Eigen::MatrixXd& A, const Eigen::VectorXd& b,
                                 int maxIterations) {
  const Eigen::Index n = A.cols();
  if (A.rows() != b.size()) fail("NNLS: ", A.rows(), " rows but ", b.size(), " targets");
  if (maxIterations <= 0) maxIterations = static_cast<int>(3 * n + 30);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(n);
  std::vector<bool> passive(static_cast<std::size_t>(n), false);
  // Scale-free tolerances (Lawson and Hanson's): the data's own units never make a gradient look
  // like zero.
  const double eps = std::numeric_limits<double>::epsilon();
  const double tol = 10 * eps * static_cast<double>(std::max<Eigen::Index>(n, A.rows())) *
                     A.cwiseAbs().colwise().sum().maxCoeff() * b.cwiseAbs().maxCoeff();
  // Least squares on the passive set only.
  auto solvePassive = [&](Eigen::VectorXd& z) {
    std::vector<Eigen::Index> cols;
    for (Eigen::Index k = 0; k < n; ++k)
      if (passive[static_cast<std::size_t>(k)]) cols.push_back(k);
    Eigen::MatrixXd sub(A.rows(), static_cast<Eigen::Index>(cols.size()));
    for (std::size_t k = 0; k < cols.size(); ++k)
      sub.col(static_cast<Eigen::Index>(k)) = A.col(cols[k]);
    const Eigen::VectorXd s = sub.colPivHouseholderQr().solve(b);
    z = Eigen::VectorXd::Zero(n);
    for (std::size_t k = 0; k < cols.size(); ++k) z[cols[k]] = s[static_cast<Eigen::Index>(k)];
  };
  for (int outer = 0; outer < maxIterations; ++outer) {
    const Eigen::VectorXd w = A.transpose() * (b - A * x);
    Eigen::Index best = -1;
    double bestW = tol;
    for (Eigen::Index k = 0; k < n; ++k)
      if (!passive[static_cast<std::size_t>(k)] && w[k] > bestW) {
        bestW = w[k];
        best = k;
      }
    if (best < 0) break;  // Kuhn–Tucker conditions hold
    passive[static_cast<std::size_t>(best)] = true;
    for (int inner = 0; inner < maxIterations; ++inner) {
      Eigen::VectorXd z;
      solvePassive(z);
      bool feasible = true;
      for (Eigen::Index k = 0; k < n; ++k)
        if (passive[static_cast<std::size_t>(k)] && z[k] <= 0) feasible = false;
      if (feasible) {
        x = z;
        break;
      }
      // Step from x toward z as far as feasibility allows, then drop the columns that hit 0.
      double alpha = 1;
      Eigen::Index blocking = -1;
      for (Eigen::Index k = 0; k < n; ++k)
        if (passive[static_cast<std::size_t>(k)] && z[k] <= 0 && x[k] / (x[k] - z[k]) < alpha) {
          alpha = x[k] / (x[k] - z[k]);
          blocking = k;
        }
      x += alpha * (z - x);
      const double small = 10 * eps * std::max(x.cwiseAbs().maxCoeff(), 1e-300);
      for (Eigen::Index k = 0; k < n; ++k)
        if (passive[static_cast<std::size_t>(k)] && (k == blocking || x[k] <= small)) {
          passive[static_cast<std::size_t>(k)] = false;
          x[k] = 0;
        }
    }
  }
  return x.cwiseMax(0.0);
}

LmResult boundedLevenbergMarquardt(const std::function<Eigen::VectorXd(const Eigen::VectorXd&)>& f,
                                   Eigen::VectorXd x, const Eigen::VectorXd& lower,
                                   int maxIterations, double tolerance) {
  const Eigen::Index n = x.size();
  x = x.cwiseMax(lower);
  Eigen::VectorXd r = f(x);
  double cost = 0.5 * r.squaredNorm();
  double lambda = 1e-3;
  LmResult out;
  if (!std::isfinite(cost)) {  // nothing to descend from: report it, never "converged"
    out.x = x;
    out.cost = cost;
    return out;
  }
  for (int it = 0; it < maxIterations; ++it) {
    out.iterations = it + 1;
    Eigen::MatrixXd J(r.size(), n);
    const double typical = 1e-2 * std::max(x.cwiseAbs().maxCoeff(), 1e-10);
    for (Eigen::Index k = 0; k < n; ++k) {
      // A step relative to the parameter's size (or to the others' when it sits at zero).
      const double h = 1.5e-8 * std::max(std::abs(x[k]), typical);
      Eigen::VectorXd xp = x;
      xp[k] += h;  // forward differences stay inside the lower bound
      J.col(k) = (f(xp) - r) / h;
    }
    if (!J.allFinite()) break;  // not converged
    const Eigen::MatrixXd JtJ = J.transpose() * J;
    const Eigen::VectorXd g = J.transpose() * r;
    // Variables held at their bound by a gradient that pushes outward stay there this step; the
    // step is solved on the others (an active-set projection, so a bound does not stall it).
    std::vector<Eigen::Index> freeVars;
    for (Eigen::Index k = 0; k < n; ++k)
      if (!(x[k] <= lower[k] + 1e-15 && g[k] > 0)) freeVars.push_back(k);
    if (freeVars.empty()) {
      out.converged = true;
      break;
    }
    const auto nf = static_cast<Eigen::Index>(freeVars.size());
    Eigen::MatrixXd Hf(nf, nf);
    Eigen::VectorXd gf(nf);
    for (Eigen::Index a = 0; a < nf; ++a) {
      gf[a] = g[freeVars[static_cast<std::size_t>(a)]];
      for (Eigen::Index b = 0; b < nf; ++b)
        Hf(a, b) =
            JtJ(freeVars[static_cast<std::size_t>(a)], freeVars[static_cast<std::size_t>(b)]);
    }
    bool improved = false;
    for (int tries = 0; tries < 30 && !improved; ++tries) {
      Eigen::MatrixXd H = Hf;
      H.diagonal() += lambda * (Hf.diagonal().array() + 1e-12).matrix();
      const Eigen::VectorXd stepFree = H.ldlt().solve(-gf);
      Eigen::VectorXd step = Eigen::VectorXd::Zero(n);
      for (Eigen::Index a = 0; a < nf; ++a)
        step[freeVars[static_cast<std::size_t>(a)]] = stepFree[a];
      const Eigen::VectorXd candidate = (x + step).cwiseMax(lower);
      const Eigen::VectorXd rc = f(candidate);
      const double c = 0.5 * rc.squaredNorm();
      if (std::isfinite(c) && c < cost) {
        const double drop = cost - c;
        const double moved = (candidate - x).norm();
        x = candidate;
        r = rc;
        cost = c;
        lambda = std::max(lambda / 3, 1e-12);
        improved = true;
        if (drop <= tolerance * std::max(cost, 1e-30) || moved <= 1e-14 * (1 + x.norm())) {
          out.converged = true;
          out.x = x;
          out.cost = cost;
          return out;
        }
      } else {
        lambda *= 4;
      }
    }
    if (!improved) {  // no downhill step at any damping: a (bounded) stationary point
      out.converged = true;
      break;
    }
  }
  out.x = x;
  out.cost = cost;
  return out;
}

nlohmann::json provenanceEntry(const std::string& kind, const nlohmann::json& inputs,
                               const nlohmann::json& settings, const nlohmann::json& residuals,
                               const std::vector<std::string>& warnings) {
  const nlohmann::json files = inputs.is_null() ? nlohmann::json::array() : inputs;
  const std::time_t now = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  std::tm utc{};
  gmtime_r(&now, &utc);
  char date[32];
  std::strftime(date, sizeof date, "%Y-%m-%dT%H:%M:%SZ", &utc);
  return {{"kind", kind},        {"date", date},         {"software_version", SKIN_VERSION},
          {"inputs", files},     {"settings", settings}, {"residuals", residuals},
          {"warnings", warnings}};
}

}  // namespace skin
