// The neural cascade (paper §6): the MLP's Jacobian and float inference, Levenberg–Marquardt with
// Bayesian regularisation at its extremes, AdamW, the cascade on a small LUT, model files, and
// the nn fit method.
#include <QTemporaryDir>
#include <QtTest>
#include <random>

#include "core/fit/fit.h"
#include "core/nn/cascade.h"
#include "core/sim/capture.h"
#include "core/spectral/table_io.h"
#include "core/util/atomic_file.h"
#include "core/workflows/nn_workflow.h"
#include "tests/test_support.h"

using namespace skin;
using namespace skin::test;

namespace {

const Lut& smallLut() {
  static const Lut lut = [] {
    LutBuildOptions o;
    o.bins = {24, 6, 24, 4};
    return buildLut(SkinModel{}, makeLutCondition("led-sphere", RigProfile{}, WavelengthGrid{}), o);
  }();
  return lut;
}

// y = sin(2x₀)·x₁ with Gaussian noise σ: a smooth target a few tanh units can represent.
void regression(std::size_t n, double sigma, Eigen::MatrixXd& X, Eigen::MatrixXd& T,
                Eigen::MatrixXd* clean = nullptr, std::uint64_t seed = 3) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  std::normal_distribution<double> g(0, sigma);
  X.resize(2, static_cast<Eigen::Index>(n));
  T.resize(1, static_cast<Eigen::Index>(n));
  if (clean) clean->resize(1, static_cast<Eigen::Index>(n));
  for (Eigen::Index i = 0; i < X.cols(); ++i) {
    X(0, i) = u(rng);
    X(1, i) = u(rng);
    const double y = std::sin(2 * X(0, i)) * X(1, i);
    if (clean) (*clean)(0, i) = y;
    T(0, i) = y + g(rng);
  }
}

}  // namespace

class NnTest : public QObject {
  Q_OBJECT
 private slots:
  // Every options struct names the field and the bad value (one bad value per field group).
  void optionsCheckNamesTheFieldAndValue() {
    auto message = [](auto options) { return errorOf([&] { options.check(); }); };
    QVERIFY(message(TrainOptions{}).isEmpty());
    TrainOptions t;
    t.method = "sgd";
    QVERIFY(message(t).contains("sgd"));
    t = {};
    t.epochs = 0;
    QVERIFY(message(t).contains("epochs") && message(t).contains("0"));
    t = {};
    t.validationFraction = 0.95;
    QVERIFY(message(t).contains("validation fraction") && message(t).contains("0.95"));
    t = {};
    t.muDecrease = 2;
    QVERIFY(message(t).contains("muDecrease = 2"));
    t = {};
    t.method = "adamw";
    t.batchSize = 0;
    QVERIFY(message(t).contains("batch size") && message(t).contains("0"));
    t.batchSize = 8;
    t.learningRate = -1;
    QVERIFY(message(t).contains("learningRate = -1"));

    QVERIFY(message(NnTrainOptions{}).isEmpty());
    NnTrainOptions n;
    n.samples = 10;
    QVERIFY(message(n).contains("samples") && message(n).contains("10"));
    n = {};
    n.hiddenDivisor = 0;
    QVERIFY(message(n).contains("hiddenDivisor"));
    n = {};
    n.hidden = std::pair<int, int>(0, 3);
    QVERIFY(message(n).contains("hidden sizes") && message(n).contains("0,3"));
    n = {};
    n.noise.a = -1;
    QVERIFY(message(n).contains("a = -1"));
    n = {};
    n.train.epochs = -3;
    QVERIFY(message(n).contains("epochs = -3"));
    workflows::NnTrainWorkflowOptions w;
    w.noiseChart = "";
    QVERIFY(message(w).contains("noise chart"));
    w = {};
    w.train.train.maxFail = -1;
    QVERIFY(message(w).contains("maxFail = -1"));
  }

  void jacobianMatchesFiniteDifferences() {
    std::mt19937_64 rng(1);
    const Mlp net({3, 5, 4, 2}, rng);
    const Eigen::Vector3d x(0.3, -0.7, 0.9);
    Eigen::VectorXd y;
    Eigen::MatrixXd J;
    net.jacobian(x, y, J);
    CHECKED(near((net.forward(x) - y).cwiseAbs().maxCoeff(), 0, 1e-14, "forward"));
    const Eigen::VectorXd w = net.parameters();
    Mlp probe = net;
    for (Eigen::Index k = 0; k < w.size(); ++k) {
      Eigen::VectorXd wp = w, wm = w;
      wp[k] += 1e-6;
      wm[k] -= 1e-6;
      probe.setParameters(wp);
      const Eigen::VectorXd yp = probe.forward(x);
      probe.setParameters(wm);
      const Eigen::VectorXd ym = probe.forward(x);
      CHECKED(near(((yp - ym) / 2e-6 - J.col(k)).cwiseAbs().maxCoeff(), 0, 1e-7,
                   qPrintable(QString("column %1").arg(k))));
    }
  }

  void floatInferenceMatchesDouble() {
    std::mt19937_64 rng(2);
    const Mlp net({4, 12, 3, 1}, rng);
    Eigen::MatrixXf X = Eigen::MatrixXf::Random(4, 1000) * 1.5f;
    const Eigen::MatrixXf Y = net.predict(X);
    for (Eigen::Index i = 0; i < X.cols(); ++i)
      CHECKED(near(Y(0, i), net.forward(X.col(i).cast<double>())[0], 1e-5, "float vs double"));
  }

  void huangSizes() {
    // Huang (2003) bounds (paper §6, Eq. 2–3): a 64×64×10×4 LUT (N = 163 840), k = 100.
    QVERIFY((huangHiddenSizes(163840, 1, 100) == std::pair<int, int>(12, 3)));
    QVERIFY((huangHiddenSizes(163840, 3, 100) == std::pair<int, int>(13, 6)));
    QVERIFY((huangHiddenSizes(10000, 1, 100) == std::pair<int, int>(3, 2)));  // clamped to ≥ 2
    QVERIFY(throws([] { huangHiddenSizes(100, 1, 0); }));
  }

  void bayesianRegularisationEstimatesTheNoise() {
    Eigen::MatrixXd X, T, clean;
    regression(3000, 0.05, X, T, &clean);
    std::mt19937_64 rng(4);
    Mlp net({2, 8, 4, 1}, rng);
    TrainOptions o;
    o.epochs = 150;
    const TrainReport r = trainMlp(net, X, T, o);
    QVERIFY2(r.effectiveParameters > 3 && r.effectiveParameters < r.parameters,
             qPrintable(QString::number(r.effectiveParameters)));
    // σ² = 1/(2β): the noise level it was trained on.
    CHECKED(near(1 / std::sqrt(2 * r.beta), 0.05, 0.01, "noise estimate"));
    double sq = 0, base = 0;
    const double mean = clean.mean();
    for (Eigen::Index i = 0; i < X.cols(); ++i) {
      sq += std::pow(net.forward(X.col(i))[0] - clean(0, i), 2);
      base += std::pow(mean - clean(0, i), 2);
    }
    QVERIFY2(std::sqrt(sq / X.cols()) < 0.02,
             qPrintable(QString::number(std::sqrt(sq / X.cols()))));
    QVERIFY(sq < 0.01 * base);
    // Deterministic with a seed.
    std::mt19937_64 rng2(4);
    Mlp again({2, 8, 4, 1}, rng2);
    trainMlp(again, X, T, o);
    QVERIFY(again.parameters() == net.parameters());
  }

  void lmStableAtExtremes() {
    // Saturated tanh units (inputs of ±1000) and a near-singular JᵀJ (two identical inputs):
    // the weights stay finite and the error never grows.
    Eigen::MatrixXd X, T;
    regression(800, 0.05, X, T);
    Eigen::MatrixXd Xs(3, X.cols());
    Xs.row(0) = 1000 * X.row(0);
    Xs.row(1) = X.row(1);
    Xs.row(2) = X.row(1);
    std::mt19937_64 rng(5);
    Mlp net({3, 6, 3, 1}, rng);
    double before = 0;
    for (Eigen::Index i = 0; i < Xs.cols(); ++i)
      before += std::pow(net.forward(Xs.col(i))[0] - T(0, i), 2);
    TrainOptions o;
    o.epochs = 60;
    o.validationFraction = 0;
    const TrainReport r = trainMlp(net, Xs, T, o);
    QVERIFY(net.parameters().allFinite());
    QVERIFY(std::isfinite(r.trainRmse));
    QVERIFY(r.trainRmse * r.trainRmse * static_cast<double>(Xs.cols()) <= before);
    // Constant targets (E_D → 0) do not break the β update.
    Eigen::MatrixXd flat = Eigen::MatrixXd::Constant(1, X.cols(), 0.25);
    std::mt19937_64 rng2(6);
    Mlp net2({2, 4, 2, 1}, rng2);
    const TrainReport r2 = trainMlp(net2, X, flat, o);
    QVERIFY(net2.parameters().allFinite() && r2.trainRmse < 0.01);
    // Bad data is named.
    Eigen::MatrixXd bad = T;
    bad(0, 3) = kNaN;
    QVERIFY(errorOf([&] { trainMlp(net2, X, bad, o); }).contains("non-finite"));
    QVERIFY(errorOf([&] { trainMlp(net2, Xs, T, o); }).contains("do not fit"));
  }

  void deterministicWhateverTheThreadCount() {
    Eigen::MatrixXd X, T;
    regression(1500, 0.05, X, T);
    TrainOptions o;
    o.epochs = 15;
    Eigen::VectorXd w[2];
    std::vector<SkinParameters> p[2];
    for (int threads : {1, 2}) {
      std::mt19937_64 rng(8);
      Mlp net({2, 6, 3, 1}, rng);
      JobContext ctx;
      ctx.threads = threads;
      trainMlp(net, X, T, o, ctx);
      w[threads - 1] = net.parameters();
    }
    QVERIFY(w[0] == w[1]);
    NnTrainOptions no;
    no.samples = 300;
    no.train.epochs = 3;
    const NnCascade c = trainCascade(SkinModel{}, RigProfile{}, smallLut(), no);
    std::vector<double> in;
    for (int i = 0; i < 20000; ++i) in.insert(in.end(), {40.0 + i % 30, 10.0, 15.0, 0.2});
    for (int threads : {1, 2}) {
      JobContext ctx;
      ctx.threads = threads;
      p[threads - 1] = c.predict(in, 20000, ctx);
    }
    for (std::size_t i = 0; i < p[0].size(); ++i) QCOMPARE(p[0][i].cm, p[1][i].cm);
    in[7] = kNaN;
    QVERIFY(errorOf([&] { c.predict(in, 20000); }).contains("row 1 is not finite"));
  }

  void adamwTrainsToo() {
    Eigen::MatrixXd X, T;
    regression(2000, 0.02, X, T);
    std::mt19937_64 rng(7);
    Mlp net({2, 8, 8, 1}, rng);
    TrainOptions o;
    o.method = "adamw";
    o.epochs = 60;
    o.learningRate = 1e-2;
    const TrainReport r = trainMlp(net, X, T, o);
    QVERIFY2(r.validationRmse < 0.06, qPrintable(QString::number(r.validationRmse)));
  }

  void cascadeBeatsTheMeanOnASmallLut() {
    const SkinModel model;
    const RigProfile rig;
    NnTrainOptions o;
    o.samples = 1500;
    o.train.epochs = 40;
    o.hidden = std::pair<int, int>(8, 4);  // Huang / 100 for 1 500 samples would be 2 × 2
    const NnCascade c = trainCascade(model, rig, smallLut(), o);
    QCOMPARE(c.nets.size(), std::size_t(4));
    QVERIFY((c.targets == std::vector<std::string>{"Cm", "betam", "Che", "Ch"}));
    QCOMPARE(c.nets[1].inputs(), 5);  // 4 features + the Cm estimate
    // Held-out LUT entries (every 7th): ∛Cm and ∛Ch errors against predicting the mean.
    std::vector<double> in;
    std::vector<SkinParameters> truth;
    const Lut& lut = smallLut();
    for (std::size_t e = 3; e < lut.entries(); e += 7) {
      const auto f = lut.featuresAt(e);
      for (int k = 0; k < 4; ++k) in.push_back(f[static_cast<std::size_t>(k)]);
      truth.push_back(lut.parametersAt(e));
    }
    const auto pred = c.predict(in, truth.size());
    double errCm = 0, errCh = 0, baseCm = 0, baseCh = 0, meanCm = 0, meanCh = 0;
    for (const auto& t : truth) {
      meanCm += std::cbrt(t.cm) / truth.size();
      meanCh += std::cbrt(t.ch) / truth.size();
    }
    double lowErr = 0, lowBase = 0, lowMean = 0;
    int lowN = 0;
    for (const auto& t : truth)
      if (t.cm <= 0.05) {
        lowMean += std::cbrt(t.ch);
        ++lowN;
      }
    lowMean /= lowN;
    for (std::size_t i = 0; i < truth.size(); ++i)
      if (truth[i].cm <= 0.05) {
        lowErr += std::abs(std::cbrt(pred[i].ch) - std::cbrt(truth[i].ch));
        lowBase += std::abs(lowMean - std::cbrt(truth[i].ch));
      }
    for (std::size_t i = 0; i < truth.size(); ++i) {
      errCm += std::abs(std::cbrt(pred[i].cm) - std::cbrt(truth[i].cm));
      errCh += std::abs(std::cbrt(pred[i].ch) - std::cbrt(truth[i].ch));
      baseCm += std::abs(meanCm - std::cbrt(truth[i].cm));
      baseCh += std::abs(meanCh - std::cbrt(truth[i].ch));
    }
    // The stated margins against the mean predictor: Cm at most a third of its error; Ch, which
    // trades off against the epidermal share Che and hides under melanin, at most 85 % over the
    // whole box and 60 % where melanin is light (Cm ≤ 0.05).
    QVERIFY2(errCm < baseCm / 3, qPrintable(QString("%1 vs %2").arg(errCm).arg(baseCm)));
    QVERIFY2(errCh < 0.85 * baseCh, qPrintable(QString("%1 vs %2").arg(errCh).arg(baseCh)));
    QVERIFY2(lowErr < 0.6 * lowBase, qPrintable(QString("%1 vs %2").arg(lowErr).arg(lowBase)));
    for (const auto& p : pred)
      QVERIFY(p.cm >= 0.002 - 1e-9 && p.cm <= 0.5 + 1e-9 && p.che >= 0 && p.che <= 0.6 + 1e-9);
    // The albedo network maps parameters back to features (L within a few units).
    const auto back = c.albedoFeatures(truth[10]);
    const auto ref = lut.interpolate(truth[10]);
    CHECKED(near(back[0], ref[0], 8, "albedo L"));
  }

  void modelFileRoundTripAndErrors() {
    const SkinModel model;
    const RigProfile rig;
    NnTrainOptions o;
    o.samples = 300;
    o.train.epochs = 5;
    o.input = NnInput::Broadband;
    const NnCascade c = trainCascade(model, rig, smallLut(), o);
    QTemporaryDir dir;
    const std::filesystem::path f = dir.filePath("m.skinnn").toStdString();
    c.save(f);
    const NnCascade back = NnCascade::load(f);
    const std::vector<double> in = {50, 10, 15, 60, 5, 20};
    const auto a = c.predict(in, 2), b = back.predict(in, 2);
    for (std::size_t i = 0; i < 2; ++i) {
      QCOMPARE(a[i].cm, b[i].cm);
      QCOMPARE(a[i].che, b[i].che);
    }
    QVERIFY(errorOf([&] { c.predict(in, 3); }).contains("expected 3 rows"));
    // Another rig, another model configuration: refused with the reason.
    RigProfile other;
    other.gamma = {0.5, 0.5, 0.5};
    QVERIFY(
        errorOf([&] { back.requireCompatible(model, other, "m.skinnn"); }).contains("rig profile"));
    SkinModelConfig cfg;
    cfg.epidermisThicknessMm = 0.25;
    QVERIFY(errorOf([&] {
              back.requireCompatible(SkinModel(cfg), rig, "m.skinnn");
            }).contains("model configuration"));
    // Corrupt files name the file and what is wrong.
    const std::string text = readTextFile(f);
    writeFileAtomic(f, text.substr(0, text.size() / 2));
    QVERIFY(errorOf([&] { NnCascade::load(f); }).contains("m.skinnn"));
    auto j = c.toJson();
    j["version"] = 7;
    QVERIFY(errorOf([&] { NnCascade::fromJson(j, "x.skinnn"); }).contains("version"));
    j = c.toJson();
    j["networks"][1]["network"]["sizes"][0] = 9;
    QVERIFY(errorOf([&] { NnCascade::fromJson(j, "x.skinnn"); }).contains("x.skinnn"));
    j = c.toJson();
    j["networks"][0]["network"]["layers"][0]["biases"][0] = "a";
    QVERIFY(errorOf([&] { NnCascade::fromJson(j, "x.skinnn"); }).contains("not a number"));
    // An Antera cascade on an LED-sphere LUT is refused.
    o.input = NnInput::Antera;
    QVERIFY(errorOf([&] { trainCascade(model, rig, smallLut(), o); }).contains("antera"));
  }

  void nnFitMethod() {
    const SkinModel model;
    const RigProfile rig;
    NnTrainOptions o;
    o.samples = 1500;
    o.train.epochs = 30;
    auto c = std::make_shared<const NnCascade>(trainCascade(model, rig, smallLut(), o));
    MapBundle truth = MapBundle::create(12, 10);
    for (std::size_t p = 0; p < truth.pixelCount(); ++p) {
      truth.channel("Cm")[p] = 0.02f + 0.002f * static_cast<float>(p % 12);
      truth.channel("betam")[p] = 0.5f;
      truth.channel("Ch")[p] = 0.05f;
      truth.channel("Che")[p] = 0.3f;
      truth.channel("mask")[p] = 1;
    }
    const CapturePair pair = renderCapturePair(model, rig, truth, 0.7);
    FitOptions fo;
    fo.pixels.whiteLevel = 0.7;
    fo.method = FitMethod::Nn;
    fo.network = c;
    const FitResult r =
        fitImages(model, rig, smallLut(), pair.broadband, &pair.blueMix, nullptr, fo);
    QCOMPARE(r.stats.counts.fitted, truth.pixelCount());
    double err = 0;
    for (std::size_t p = 0; p < truth.pixelCount(); ++p)
      err += std::abs(r.maps.channel("Cm")[p] - truth.channel("Cm")[p]) / truth.pixelCount();
    QVERIFY2(err < 0.015, qPrintable(QString::number(err)));
    QVERIFY(r.maps.metadata.contains("network"));
    fo.mode = FitMode::Broadband;
    QVERIFY(errorOf([&] {
              fitImages(model, rig, smallLut(), pair.broadband, nullptr, nullptr, fo);
            }).contains("broadband+blue input"));
    fo.network = nullptr;
    QVERIFY(errorOf([&] {
              fitImages(model, rig, smallLut(), pair.broadband, &pair.blueMix, nullptr, fo);
            }).contains("--model"));
  }

  void anteraCascadeTakesCmAndCh() {
    // On an albedo light's LUT: βm and Che are estimated, the given Cm and Ch pass through.
    static const Lut d65 = [] {
      LutBuildOptions o;
      o.bins = {16, 5, 16, 4};
      return buildLut(SkinModel{}, makeLutCondition("D65", RigProfile{}, WavelengthGrid{}), o);
    }();
    NnTrainOptions o;
    o.input = NnInput::Antera;
    o.samples = 600;
    o.train.epochs = 10;
    const NnCascade c = trainCascade(SkinModel{}, RigProfile{}, d65, o);
    QVERIFY((c.targets == std::vector<std::string>{"betam", "Che"}));
    QCOMPARE(c.fixedInputs(), 5);
    QCOMPARE(nnLutCondition(NnInput::Antera, std::nullopt, RigProfile{}), std::string("D65"));
    const SkinParameters truth{0.03, 0.4, 0.06, 0.2};
    const auto f = d65.interpolate(truth);
    const std::vector<double> in = {f[0], f[1], f[2], truth.cm, truth.ch};
    const SkinParameters p = c.predict(in, 1)[0];
    CHECKED(near(p.cm, truth.cm, 1e-5, "Cm passes through"));
    CHECKED(near(p.ch, truth.ch, 1e-5, "Ch passes through"));
    QVERIFY(p.betam >= 0 && p.betam <= 1 && p.che >= 0 && p.che <= 0.6);
  }

  void noiseFromChartPatches() {
    ChartSample s;
    const double a = 2e-4, b = 1e-6, white = 0.8;
    for (int i = 0; i < 24; ++i) {
      ChartPatch p;
      p.index = i + 1;
      const double mu = 0.03 + 0.035 * i;
      p.rgb = Vec3::Constant(mu * white);
      p.stddev = Vec3::Constant(std::sqrt(a * mu + b) * white);
      s.patches.push_back(p);
    }
    s.patches[18].rgb = Vec3::Constant(0.9 * white);  // patch 19 reflects 0.9
    s.patches[18].stddev = Vec3::Constant(std::sqrt(a * 0.9 + b) * white);
    const NoiseModel m = estimateNoise(s);
    CHECKED(near(m.a, a, 1e-9, "a"));
    CHECKED(near(m.b, b, 1e-9, "b"));
    s.patches[18].rgb = Vec3::Zero();
    QVERIFY(errorOf([&] { estimateNoise(s, "c.exr"); }).contains("c.exr"));
  }
};

QTEST_GUILESS_MAIN(NnTest)
#include "test_nn.moc"
