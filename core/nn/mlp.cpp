#include "core/nn/mlp.h"

#include <cmath>

#include "core/util/error.h"

namespace skin {

Mlp::Mlp(std::vector<int> sizes, std::mt19937_64& rng) : sizes_(std::move(sizes)) {
  if (sizes_.size() < 2) fail("a network needs an input and an output layer");
  for (int s : sizes_)
    if (s < 1 || s > 100000) fail("a network layer must have 1..100000 nodes, got ", s);
  std::uniform_real_distribution<double> u(-1, 1);
  for (std::size_t l = 0; l + 1 < sizes_.size(); ++l) {
    const int in = sizes_[l], out = sizes_[l + 1];
    Eigen::MatrixXd W(out, in);
    Eigen::VectorXd b(out);
    for (int r = 0; r < out; ++r) {
      for (int c = 0; c < in; ++c) W(r, c) = u(rng);
      b[r] = u(rng);
    }
    if (l + 2 < sizes_.size()) {
      // Nguyen–Widrow: rows scaled to 0.7·H^(1/n) so the tanh units tile the input range.
      const double beta = 0.7 * std::pow(static_cast<double>(out), 1.0 / in);
      for (int r = 0; r < out; ++r) {
        const double norm = W.row(r).norm();
        if (norm > 0) W.row(r) *= beta / norm;
        b[r] *= beta;
      }
    } else {
      W *= 0.5;
      b *= 0.5;
    }
    weights_.push_back(std::move(W));
    biases_.push_back(std::move(b));
  }
  refreshFloat();
}

int Mlp::parameterCount() const {
  int n = 0;
  for (std::size_t l = 0; l < weights_.size(); ++l)
    n += static_cast<int>(weights_[l].size() + biases_[l].size());
  return n;
}

Eigen::VectorXd Mlp::parameters() const {
  Eigen::VectorXd w(parameterCount());
  Eigen::Index k = 0;
  for (std::size_t l = 0; l < weights_.size(); ++l) {
    for (Eigen::Index r = 0; r < weights_[l].rows(); ++r)
      for (Eigen::Index c = 0; c < weights_[l].cols(); ++c) w[k++] = weights_[l](r, c);
    for (Eigen::Index r = 0; r < biases_[l].size(); ++r) w[k++] = biases_[l][r];
  }
  return w;
}

void Mlp::setParameters(const Eigen::VectorXd& w) {
  if (w.size() != parameterCount())
    fail("network parameters: expected ", parameterCount(), " values, got ", w.size());
  Eigen::Index k = 0;
  for (std::size_t l = 0; l < weights_.size(); ++l) {
    for (Eigen::Index r = 0; r < weights_[l].rows(); ++r)
      for (Eigen::Index c = 0; c < weights_[l].cols(); ++c) weights_[l](r, c) = w[k++];
    for (Eigen::Index r = 0; r < biases_[l].size(); ++r) biases_[l][r] = w[k++];
  }
  refreshFloat();
}

void Mlp::refreshFloat() {
  weightsF_.clear();
  biasesF_.clear();
  for (std::size_t l = 0; l < weights_.size(); ++l) {
    weightsF_.push_back(weights_[l].cast<float>());
    biasesF_.push_back(biases_[l].cast<float>());
  }
}

Eigen::VectorXd Mlp::forward(const Eigen::VectorXd& x) const {
  Eigen::VectorXd a = x;
  for (std::size_t l = 0; l < weights_.size(); ++l) {
    a = weights_[l] * a + biases_[l];
    if (l + 1 < weights_.size()) a = a.array().tanh();
  }
  return a;
}

void Mlp::jacobian(const Eigen::VectorXd& x, Eigen::VectorXd& y, Eigen::MatrixXd& J) const {
  const std::size_t L = weights_.size();
  std::vector<Eigen::VectorXd> act(L + 1);  // act[0] = x, act[l] = output of layer l
  act[0] = x;
  for (std::size_t l = 0; l < L; ++l) {
    act[l + 1] = weights_[l] * act[l] + biases_[l];
    if (l + 1 < L) act[l + 1] = act[l + 1].array().tanh();
  }
  y = act[L];
  const int m = outputs();
  J.resize(m, parameterCount());
  // Offsets of each layer's block in the parameter vector.
  std::vector<Eigen::Index> offset(L);
  Eigen::Index k = 0;
  for (std::size_t l = 0; l < L; ++l) {
    offset[l] = k;
    k += weights_[l].size() + biases_[l].size();
  }
  // delta = ∂y/∂(pre-activation of layer l), m × sizes[l+1]; back from the linear output.
  Eigen::MatrixXd delta = Eigen::MatrixXd::Identity(m, m);
  for (std::size_t l = L; l-- > 0;) {
    const Eigen::Index rows = weights_[l].rows(), cols = weights_[l].cols();
    for (Eigen::Index r = 0; r < rows; ++r) {
      for (Eigen::Index c = 0; c < cols; ++c)
        J.col(offset[l] + r * cols + c) = delta.col(r) * act[l][c];
      J.col(offset[l] + rows * cols + r) = delta.col(r);
    }
    if (l > 0) {
      // Through W and the tanh of the layer below: d tanh = 1 - a².
      delta = (delta * weights_[l]).array().rowwise() * (1.0 - act[l].array().square()).transpose();
    }
  }
}

Eigen::MatrixXf Mlp::predict(const Eigen::MatrixXf& X) const {
  Eigen::MatrixXf a = X;
  for (std::size_t l = 0; l < weightsF_.size(); ++l) {
    Eigen::MatrixXf z(weightsF_[l].rows(), a.cols());
    z.noalias() = weightsF_[l] * a;
    z.colwise() += biasesF_[l];
    if (l + 1 < weightsF_.size())
      a = z.array().tanh();
    else
      a = std::move(z);
  }
  return a;
}

nlohmann::json Mlp::toJson() const {
  nlohmann::json layers = nlohmann::json::array();
  for (std::size_t l = 0; l < weights_.size(); ++l) {
    nlohmann::json W = nlohmann::json::array();
    for (Eigen::Index r = 0; r < weights_[l].rows(); ++r) {
      nlohmann::json row = nlohmann::json::array();
      for (Eigen::Index c = 0; c < weights_[l].cols(); ++c) row.push_back(weights_[l](r, c));
      W.push_back(row);
    }
    layers.push_back({{"weights", W},
                      {"biases", std::vector<double>(biases_[l].data(),
                                                     biases_[l].data() + biases_[l].size())}});
  }
  return {{"sizes", sizes_}, {"layers", layers}};
}

Mlp Mlp::fromJson(const nlohmann::json& j, const std::string& where) {
  if (!j.is_object() || !j.contains("sizes") || !j["sizes"].is_array() || !j.contains("layers") ||
      !j["layers"].is_array())
    fail(where, ": a network needs 'sizes' and 'layers'");
  Mlp net;
  for (std::size_t i = 0; i < j["sizes"].size(); ++i) {
    const auto& s = j["sizes"][i];
    if (!s.is_number_integer() || s.get<std::int64_t>() < 1 || s.get<std::int64_t>() > 100000)
      fail(where, ": 'sizes[", i, "]' = ", s.dump(), " is not an integer 1..100000");
    net.sizes_.push_back(static_cast<int>(s.get<std::int64_t>()));
  }
  if (net.sizes_.size() < 2 || j["layers"].size() != net.sizes_.size() - 1)
    fail(where, ": ", j["layers"].size(), " layers do not match sizes of length ",
         net.sizes_.size());
  for (std::size_t l = 0; l + 1 < net.sizes_.size(); ++l) {
    const auto& layer = j["layers"][l];
    const int in = net.sizes_[l], out = net.sizes_[l + 1];
    if (!layer.is_object() || !layer.contains("weights") || !layer["weights"].is_array() ||
        layer["weights"].size() != static_cast<std::size_t>(out) || !layer.contains("biases") ||
        !layer["biases"].is_array() || layer["biases"].size() != static_cast<std::size_t>(out))
      fail(where, ": layer ", l, " must have ", out, " weight rows and ", out, " biases");
    for (int r = 0; r < out; ++r) {  // shapes first, before anything is allocated
      const auto& row = layer["weights"][static_cast<std::size_t>(r)];
      if (!row.is_array() || row.size() != static_cast<std::size_t>(in))
        fail(where, ": layer ", l, " row ", r, " must have ", in, " weights");
    }
    Eigen::MatrixXd W(out, in);
    Eigen::VectorXd b(out);
    for (int r = 0; r < out; ++r) {
      const auto& row = layer["weights"][static_cast<std::size_t>(r)];
      for (int c = 0; c < in; ++c) {
        if (!row[static_cast<std::size_t>(c)].is_number())
          fail(where, ": layer ", l, " weight [", r, "][", c, "] is not a number");
        W(r, c) = row[static_cast<std::size_t>(c)].get<double>();
      }
      if (!layer["biases"][static_cast<std::size_t>(r)].is_number())
        fail(where, ": layer ", l, " holds a bias that is not a number");
      b[r] = layer["biases"][static_cast<std::size_t>(r)].get<double>();
    }
    // Finite in float too: inference runs in float.
    if (!W.allFinite() || !b.allFinite() || !W.cast<float>().allFinite() ||
        !b.cast<float>().allFinite())
      fail(where, ": layer ", l, " holds values that are not finite in float");
    net.weights_.push_back(std::move(W));
    net.biases_.push_back(std::move(b));
  }
  net.refreshFloat();
  return net;
}

std::pair<int, int> huangHiddenSizes(std::size_t samples, int outputs, double k) {
  if (!(k > 0)) fail("the hidden-size divisor k must be positive, got ", k);
  const double N = static_cast<double>(samples), m = outputs;
  const double u1 = std::sqrt((m + 2) * N) + 2 * std::sqrt(N / (m + 2));
  const double u2 = m * std::sqrt(N / (m + 2));
  const double h1 = std::ceil(u1 / k), h2 = std::ceil(u2 / k);
  if (!(h1 <= 4096 && h2 <= 4096))
    fail("hidden sizes ", h1, " and ", h2, " from k = ", k, " exceed 4096 nodes; use a larger k");
  return {std::max(2, static_cast<int>(h1)), std::max(2, static_cast<int>(h2))};
}

}  // namespace skin
