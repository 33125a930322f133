#include "core/nn/train.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <numeric>
#include <random>

#include "core/util/error.h"

namespace skin {

nlohmann::json TrainReport::toJson() const {
  return {
      {"method", method},
      {"epochs", epochs},
      {"parameters", parameters},
      {"train_samples", trainSamples},
      {"validation_samples", validationSamples},
      {"train_rmse", trainRmse},
      {"validation_rmse", validationRmse},
      // γ, α and β are lm-br's (for the weights returned); AdamW has none.
      {"effective_parameters", method == "lm-br" ? nlohmann::json(effectiveParameters) : nullptr},
      {"alpha", method == "lm-br" ? nlohmann::json(alpha) : nullptr},
      {"beta", method == "lm-br" ? nlohmann::json(beta) : nullptr},
      {"seconds", seconds},
      {"stop", stopReason}};
}

namespace {

// Every reduction over the samples uses the same fixed partition into chunks, so a sum never
// depends on the thread count, and the training error of the same weights is the same number
// whichever function computes it (the LM accept test compares them).
std::size_t chunkCount(std::size_t samples) {
  return std::max<std::size_t>(1, std::min<std::size_t>(8, samples / 256));
}

// Σ ||y - t||² over the given sample columns.
double sumSquaredError(const Mlp& net, const Eigen::MatrixXd& X, const Eigen::MatrixXd& T,
                       const std::vector<Eigen::Index>& cols, const JobContext& ctx) {
  const std::size_t chunks = chunkCount(cols.size());
  std::vector<double> partial(chunks, 0.0);
  parallelFor(
      chunks,
      [&](std::size_t b, std::size_t e) {
        for (std::size_t c = b; c < e; ++c)
          for (std::size_t i = c * cols.size() / chunks; i < (c + 1) * cols.size() / chunks; ++i)
            partial[c] += (net.forward(X.col(cols[i])) - T.col(cols[i])).squaredNorm();
      },
      ctx, 1);
  return std::accumulate(partial.begin(), partial.end(), 0.0);
}

// JᵀJ and Jᵀ(t − y) with J = ∂y/∂w, accumulated in fixed chunks (deterministic whatever the
// thread count) and never stored whole.
void normalEquations(const Mlp& net, const Eigen::MatrixXd& X, const Eigen::MatrixXd& T,
                     const std::vector<Eigen::Index>& cols, Eigen::MatrixXd& JtJ,
                     Eigen::VectorXd& Jte, double& sse, const JobContext& ctx) {
  const int n = net.parameterCount();
  const std::size_t chunks = chunkCount(cols.size());
  std::vector<Eigen::MatrixXd> A(chunks, Eigen::MatrixXd::Zero(n, n));
  std::vector<Eigen::VectorXd> g(chunks, Eigen::VectorXd::Zero(n));
  std::vector<double> e2(chunks, 0.0);
  parallelFor(
      chunks,
      [&](std::size_t b, std::size_t e) {
        Eigen::VectorXd y;
        Eigen::MatrixXd J;
        for (std::size_t c = b; c < e; ++c)
          for (std::size_t i = c * cols.size() / chunks; i < (c + 1) * cols.size() / chunks; ++i) {
            net.jacobian(X.col(cols[i]), y, J);
            const Eigen::VectorXd err = T.col(cols[i]) - y;
            A[c].selfadjointView<Eigen::Lower>().rankUpdate(J.transpose());
            g[c].noalias() += J.transpose() * err;
            e2[c] += err.squaredNorm();
          }
      },
      ctx, 1);
  JtJ = Eigen::MatrixXd::Zero(n, n);
  Jte = Eigen::VectorXd::Zero(n);
  sse = 0;
  for (std::size_t c = 0; c < chunks; ++c) {
    JtJ += A[c];
    Jte += g[c];
    sse += e2[c];
  }
  JtJ = JtJ.selfadjointView<Eigen::Lower>();
}

}  // namespace

void TrainOptions::check() const {
  if (method != "lm-br" && method != "adamw")
    fail("training method '", method, "' is not lm-br or adamw");
  if (!(validationFraction >= 0 && validationFraction < 0.9))
    fail("the validation fraction must be in [0, 0.9), got ", validationFraction);
  if (epochs < 1) fail("training needs at least one epoch, got epochs = ", epochs);
  if (maxFail < 0) fail("training: maxFail = ", maxFail, ": expected 0 (never) or more");
  if (method == "lm-br") {
    if (!(mu > 0 && muIncrease > 1 && muDecrease > 0 && muDecrease < 1 && muMax > mu) ||
        !std::isfinite(muMax) || !std::isfinite(muIncrease))
      fail("lm-br: need mu > 0, mu increase > 1, 0 < mu decrease < 1 and mu max > mu, got mu = ",
           mu, ", muIncrease = ", muIncrease, ", muDecrease = ", muDecrease, ", muMax = ", muMax);
  } else {
    if (batchSize < 1) fail("adamw: the batch size must be at least 1, got ", batchSize);
    if (!(learningRate > 0) || !(weightDecay >= 0) || !std::isfinite(learningRate) ||
        !std::isfinite(weightDecay))
      fail("adamw: need a positive learning rate and a weight decay >= 0, got learningRate = ",
           learningRate, ", weightDecay = ", weightDecay);
  }
}

namespace {

// The state both trainers share: the seeded split, the best weights by validation error and the
// early stop.
struct Trainer {
  Mlp& net;
  const Eigen::MatrixXd& X;
  const Eigen::MatrixXd& T;
  const TrainOptions& o;
  const JobContext& ctx;
  JobContext quiet;  // the same cancel token and threads, no progress of its own
  std::mt19937_64 rng;
  std::vector<Eigen::Index> train, val;
  TrainReport rep;
  double Ne = 0, Nw = 0;
  Eigen::VectorXd w, best;
  double bestVal = 0;
  int fails = 0;

  Trainer(Mlp& n, const Eigen::MatrixXd& x, const Eigen::MatrixXd& t, const TrainOptions& options,
          const JobContext& c)
      : net(n), X(x), T(t), o(options), ctx(c), rng(options.seed) {
    quiet.cancel = ctx.cancel;
    quiet.threads = ctx.threads;
    // Seeded split.
    std::vector<Eigen::Index> order(static_cast<std::size_t>(X.cols()));
    std::iota(order.begin(), order.end(), Eigen::Index(0));
    std::shuffle(order.begin(), order.end(), rng);
    const auto nVal =
        static_cast<std::size_t>(o.validationFraction * static_cast<double>(order.size()));
    train.assign(order.begin(), order.end() - static_cast<std::ptrdiff_t>(nVal));
    val.assign(order.end() - static_cast<std::ptrdiff_t>(nVal), order.end());
    if (train.size() < 2) fail("training needs at least two samples, got ", train.size());
    rep.method = o.method;
    rep.parameters = net.parameterCount();
    rep.trainSamples = train.size();
    rep.validationSamples = val.size();
    Ne = static_cast<double>(train.size()) * net.outputs();
    Nw = net.parameterCount();
    w = net.parameters();
    best = w;
    bestVal = validationError();
    rep.stopReason = "epochs";
  }

  double validationError() const {
    return val.empty() ? 0.0 : sumSquaredError(net, X, T, val, quiet);
  }
  // After each epoch: keep the weights if the validation error improved (onBest records what
  // belongs to them), and say whether to stop early.
  bool endEpoch(int epoch, const std::function<void()>& onBest) {
    rep.epochs = epoch + 1;
    ctx.report(static_cast<double>(epoch + 1) / o.epochs);
    const double v = validationError();
    if (v < bestVal || val.empty()) {
      bestVal = v;
      best = w;
      fails = 0;
      onBest();
      return false;
    }
    if (o.maxFail > 0 && ++fails >= o.maxFail) {
      rep.stopReason = "validation error stopped improving";
      return true;
    }
    return false;
  }

  // Levenberg–Marquardt with Bayesian regularisation (MacKay 1992, trainbr).
  void lmBr() {
    Eigen::MatrixXd JtJ;
    Eigen::VectorXd Jte;
    double ED = 0;
    normalEquations(net, X, T, train, JtJ, Jte, ED, quiet);
    // Foresee and Hagan's start, α = 0 and β = 1: the first step fits the data unregularised.
    // (trainbr's start, α = N_w / 2E_W from the random initial weights, weighs the prior so
    // heavily against a poor first fit that a network can settle on the constant output.)
    double gamma = Nw, EW = std::max(w.squaredNorm(), 1e-12);
    double alpha = 0, beta = 1;
    double mu = o.mu;
    rep.effectiveParameters = gamma;
    for (int epoch = 0; epoch < o.epochs; ++epoch) {
      if (ctx.cancelled()) throw Cancelled();
      const double F = beta * ED + alpha * w.squaredNorm();
      bool accepted = false;
      while (!accepted && mu <= o.muMax) {
        // ∇F = −2βJᵀ(t − y) + 2αw with J = ∂y/∂w; Gauss–Newton Hessian 2(βJᵀJ + αI).
        // The damping scales with β so that it still damps when β is huge (noise-free data).
        Eigen::MatrixXd H = beta * JtJ;
        H.diagonal().array() += alpha + beta * mu;
        const Eigen::VectorXd step = H.ldlt().solve(beta * Jte - alpha * w);
        const Eigen::VectorXd trial = w + step;
        net.setParameters(trial);
        const double EDt = sumSquaredError(net, X, T, train, quiet);
        const double Ft = beta * EDt + alpha * trial.squaredNorm();
        if (std::isfinite(Ft) && Ft < F) {
          w = trial;
          mu = std::max(mu * o.muDecrease, 1e-20);
          accepted = true;
        } else {
          mu *= o.muIncrease;
        }
      }
      if (!accepted) {
        net.setParameters(w);
        rep.stopReason = "mu reached its maximum";
        break;
      }
      normalEquations(net, X, T, train, JtJ, Jte, ED, quiet);
      // MacKay's updates: γ = N_w − α tr((βJᵀJ + αI)⁻¹), α = γ / 2E_W, β = (N_e − γ) / 2E_D.
      Eigen::MatrixXd A = beta * JtJ;
      A.diagonal().array() += alpha;
      const Eigen::MatrixXd inv = A.ldlt().solve(Eigen::MatrixXd::Identity(A.rows(), A.cols()));
      const double g = alpha == 0 ? Nw : Nw - alpha * inv.trace();
      if (std::isfinite(g)) gamma = std::clamp(g, 1e-6, Nw);
      EW = std::max(w.squaredNorm(), 1e-12);
      const double nextAlpha = gamma / (2 * EW);
      const double nextBeta = std::max(Ne - gamma, 1.0) / (2 * std::max(ED, 1e-300));
      if (std::isfinite(nextAlpha) && std::isfinite(nextBeta)) {  // else keep the last ones
        alpha = nextAlpha;
        beta = nextBeta;
      }
      if (endEpoch(epoch, [&] {  // the report describes the weights returned
            rep.effectiveParameters = gamma;
            rep.alpha = alpha;
            rep.beta = beta;
          }))
        break;
    }
  }

  void adamW() {
    // AdamW on minibatches of the mean squared error.
    Eigen::VectorXd m = Eigen::VectorXd::Zero(w.size()), v2 = Eigen::VectorXd::Zero(w.size());
    const double b1 = 0.9, b2 = 0.999, eps = 1e-8;
    long step = 0;
    Eigen::VectorXd y;
    Eigen::MatrixXd J;
    for (int epoch = 0; epoch < o.epochs; ++epoch) {
      if (ctx.cancelled()) throw Cancelled();
      std::shuffle(train.begin(), train.end(), rng);
      for (std::size_t start = 0; start < train.size();
           start += static_cast<std::size_t>(o.batchSize)) {
        const std::size_t end =
            std::min(train.size(), start + static_cast<std::size_t>(o.batchSize));
        Eigen::VectorXd grad = Eigen::VectorXd::Zero(w.size());
        for (std::size_t i = start; i < end; ++i) {
          net.jacobian(X.col(train[i]), y, J);
          grad.noalias() -= 2.0 * J.transpose() * (T.col(train[i]) - y);
        }
        grad /= static_cast<double>(end - start);
        ++step;
        m = b1 * m + (1 - b1) * grad;
        v2 = b2 * v2 + (1 - b2) * grad.cwiseProduct(grad);
        const Eigen::VectorXd mh = m / (1 - std::pow(b1, step));
        const Eigen::VectorXd vh = v2 / (1 - std::pow(b2, step));
        w -= o.learningRate * (mh.array() / (vh.array().sqrt() + eps)).matrix() +
             o.learningRate * o.weightDecay * w;
        net.setParameters(w);
      }
      if (endEpoch(epoch, [] {})) break;
    }
  }
};

}  // namespace

TrainReport trainMlp(Mlp& net, const Eigen::MatrixXd& X, const Eigen::MatrixXd& T,
                     const TrainOptions& o, const JobContext& ctx) {
  const auto t0 = std::chrono::steady_clock::now();
  if (X.cols() != T.cols() || X.rows() != net.inputs() || T.rows() != net.outputs())
    fail("training data: ", X.rows(), "x", X.cols(), " inputs and ", T.rows(), "x", T.cols(),
         " targets do not fit a ", net.inputs(), "-input, ", net.outputs(), "-output network");
  if (!X.allFinite() || !T.allFinite()) fail("training data holds non-finite values");
  o.check();
  // JᵀJ is N_w × N_w per chunk and inverted every epoch: beyond a few thousand weights AdamW
  // is the method (the paper's networks have tens).
  if (o.method == "lm-br" && net.parameterCount() > 2000)
    fail("lm-br: the network has ", net.parameterCount(),
         " weights; beyond 2000 use the adamw trainer");
  Trainer t(net, X, T, o, ctx);
  if (o.method == "lm-br")
    t.lmBr();
  else
    t.adamW();
  TrainReport& rep = t.rep;
  net.setParameters(t.best);
  rep.trainRmse = std::sqrt(sumSquaredError(net, X, T, t.train, t.quiet) / t.Ne);
  rep.validationRmse =
      t.val.empty() ? 0.0
                    : std::sqrt(t.bestVal / (static_cast<double>(t.val.size()) * net.outputs()));
  rep.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return rep;
}

}  // namespace skin
