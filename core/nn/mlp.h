#pragma once
// A small multilayer perceptron as the paper's §6 uses: tanh hidden layers and a linear output
// layer, trained in double precision and evaluated in float blocks of pixels.
#include <Eigen/Core>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <random>
#include <vector>

namespace skin {

class Mlp {
 public:
  Mlp() = default;
  // sizes = {inputs, hidden..., outputs}; weights drawn by Nguyen–Widrow from `rng`.
  Mlp(std::vector<int> sizes, std::mt19937_64& rng);

  const std::vector<int>& sizes() const { return sizes_; }
  int inputs() const { return sizes_.front(); }
  int outputs() const { return sizes_.back(); }
  int parameterCount() const;
  // All weights and biases in one vector (layer by layer: W row-major, then b).
  Eigen::VectorXd parameters() const;
  void setParameters(const Eigen::VectorXd& w);

  Eigen::VectorXd forward(const Eigen::VectorXd& x) const;
  // Outputs y and their Jacobian ∂y/∂w (outputs × parameterCount) for one sample.
  void jacobian(const Eigen::VectorXd& x, Eigen::VectorXd& y, Eigen::MatrixXd& J) const;
  // Columns of X are samples: Y = net(X), in float (Eigen's vectorised tanh).
  Eigen::MatrixXf predict(const Eigen::MatrixXf& X) const;

  nlohmann::json toJson() const;
  // Throws skin::Error naming `where` on a malformed network.
  static Mlp fromJson(const nlohmann::json& j, const std::string& where);

 private:
  std::vector<int> sizes_;
  std::vector<Eigen::MatrixXd> weights_;  // layer l: sizes[l+1] × sizes[l]
  std::vector<Eigen::VectorXd> biases_;
  std::vector<Eigen::MatrixXf> weightsF_;  // float copies for predict
  std::vector<Eigen::VectorXf> biasesF_;
  void refreshFloat();
};

// Huang (2003) hidden sizes for N samples and m outputs, divided by k (paper Eq. 2–3):
// U1 = √((m+2)N) + 2√(N/(m+2)), U2 = m√(N/(m+2)); each ⌈U/k⌉ and at least 2.
std::pair<int, int> huangHiddenSizes(std::size_t samples, int outputs, double k);

}  // namespace skin
