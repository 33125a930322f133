#pragma once
// Training for the small networks of §6: Levenberg–Marquardt with Bayesian regularisation
// (MacKay 1992; the trainbr updates of α, β and the effective parameter count γ, docs/nn.md),
// or AdamW (decoupled weight decay) for larger networks; both stop early on a validation split
// and are deterministic for a seed.
#include <Eigen/Core>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>

#include "core/jobs/job.h"
#include "core/nn/mlp.h"

namespace skin {

struct TrainOptions {
  std::string method = "lm-br";  // lm-br | adamw
  int epochs = 300;
  double validationFraction = 0.15;
  int maxFail = 10;  // epochs without a better validation error before stopping; 0: never
  std::uint64_t seed = 1;
  // LM (MATLAB trainbr defaults)
  double mu = 0.005, muDecrease = 0.1, muIncrease = 10, muMax = 1e10;
  // AdamW
  double learningRate = 3e-3, weightDecay = 1e-5;
  int batchSize = 256;
  // Throws skin::Error naming the field and its value: an unknown method, no epoch, a
  // validation fraction outside [0, 0.9), a negative maxFail, and the chosen method's settings
  // (lm-br: mu > 0, 0 < muDecrease < 1, muIncrease > 1, muMax > mu; adamw: batchSize >= 1,
  // learningRate > 0, weightDecay >= 0). trainMlp checks.
  void check() const;
};

struct TrainReport {
  std::string method;
  int epochs = 0, parameters = 0;
  std::size_t trainSamples = 0, validationSamples = 0;
  double trainRmse = 0, validationRmse = 0;
  double effectiveParameters = 0;  // γ (lm-br)
  double alpha = 0, beta = 0;      // the final hyperparameters (lm-br)
  double seconds = 0;
  std::string stopReason;
  nlohmann::json toJson() const;
};

// Fits net to targets T (outputs × n) from inputs X (inputs × n), columns are samples; the last
// validationFraction of a seeded shuffle is held out. Returns the weights with the best
// validation error. Throws skin::Error on mismatched sizes or non-finite data.
TrainReport trainMlp(Mlp& net, const Eigen::MatrixXd& X, const Eigen::MatrixXd& T,
                     const TrainOptions& options, const JobContext& ctx = {});

}  // namespace skin
