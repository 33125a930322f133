// The relighting renderer: profile tables whose totals are the albedo, energy conservation on a
// flat patch for every scattering method, a sharp edge softening more under warm light than
// under blue (paper §7.1), effects that are not listed cost nothing, the specular layer, height
// map shadows, meshes through a camera, and clear errors for bad geometry.
#include <QTemporaryDir>
#include <QTest>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <random>

#include "core/color/conversions.h"
#include "core/maps/maps_ops.h"
#include "core/maps/pixels.h"
#include "core/render/render.h"
#include "core/render/renderer.h"
#include "core/rig/rig_profile.h"
#include "core/workflows/render_workflow.h"
#include "tests/test_support.h"

using namespace skin;
using skin::test::errorOf;
using skin::test::near;

namespace {

const SkinModel& model() {
  static const SkinModel m;
  return m;
}

MapBundle uniformMaps(int w, int h, SkinParameters p = {}, double pitchMm = 0.1) {
  MapBundle m = MapBundle::create(w, h);
  for (std::size_t i = 0; i < m.pixelCount(); ++i) {
    m.channel("Cm")[i] = static_cast<float>(p.cm);
    m.channel("betam")[i] = static_cast<float>(p.betam);
    m.channel("Ch")[i] = static_cast<float>(p.ch);
    m.channel("Che")[i] = static_cast<float>(p.che);
    m.channel("Che_total")[i] = static_cast<float>(p.cheAbsolute());
    m.channel("mask")[i] = 1;
  }
  m.metadata["pixel_mm"] = pitchMm;
  return m;
}

// A small table keeps the tests fast; the bench measures the default.
RenderOptions quickOptions() {
  RenderOptions o;
  o.profiles.bins = {3, 1, 3, 1};
  o.profiles.shells = 28;
  o.profiles.qSamples = 2048;
  o.effects = {RenderEffect::Subsurface};
  return o;
}

double luminance(const Image& img, std::size_t p) {
  return linearSrgbToXyz(Vec3(img.at(p, 0), img.at(p, 1), img.at(p, 2))).y();
}

// Distance (mm) over which the luminance along row y rises from 10 % to 90 % of its step.
double edgeWidthMm(const Image& img, int y, double pitchMm) {
  std::vector<double> row;
  for (int x = 0; x < img.width; ++x)
    row.push_back(luminance(img, static_cast<std::size_t>(y * img.width + x)));
  const double lo = row.front(), hi = row.back();
  auto crossing = [&](double level) -> double {
    const double v = lo + level * (hi - lo);
    for (std::size_t x = 1; x < row.size(); ++x)
      if ((row[x - 1] - v) * (row[x] - v) <= 0 && row[x] != row[x - 1])
        return static_cast<double>(x - 1) + (v - row[x - 1]) / (row[x] - row[x - 1]);
    return NAN;
  };
  return std::abs(crossing(0.9) - crossing(0.1)) * pitchMm;
}

// A blood checkerboard with freckles: texture for the scattering to soften.
MapBundle texturedMaps(int w, int h, double pitchMm) {
  MapBundle maps = uniformMaps(w, h, {0.03, 0.5, 0.05, 0.25}, pitchMm);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const std::size_t p = static_cast<std::size_t>(y * w + x);
      maps.channel("Ch")[p] = ((x / 8 + y / 8) % 2) ? 0.2f : 0.02f;
      maps.channel("Cm")[p] = (x * 7 + y * 3) % 11 == 0 ? 0.2f : 0.03f;
    }
  return maps;
}

// The Gaussian method as it was before its blurs ran in bands on 4-channel images (one
// normalised full-size level per width, cv::resize up from the reduced copies): the reference
// the optimised renderer must reproduce. Maps, uniform light of intensity 1, sss only.
Image gaussiansReference(const MapBundle& maps, const RenderOptions& o) {
  const RigProfile rig;
  const auto weights = renderWeights(model(), rig, o);
  const Image albedo = albedoImage(model(), maps, weights);
  const auto table = profileTableFor(model(), weights, o.profiles);
  const int w = maps.width, h = maps.height;
  const std::size_t n = maps.pixelCount();
  const double pitch = maps.metadata.value("pixel_mm", 0.1);
  auto blur = [](const cv::Mat& src, double sigmaPx) {
    cv::Mat out;
    int factor = 1;
    while (sigmaPx / (factor * 2) >= 4 && std::min(src.rows, src.cols) / (factor * 2) >= 8)
      factor *= 2;
    if (factor == 1) {
      cv::GaussianBlur(src, out, cv::Size(0, 0), sigmaPx, sigmaPx, cv::BORDER_REFLECT);
      return out;
    }
    cv::Mat small, blurred;
    cv::resize(src, small,
               cv::Size((src.cols + factor - 1) / factor, (src.rows + factor - 1) / factor), 0, 0,
               cv::INTER_AREA);
    const double rest =
        std::sqrt(std::max(0.25, sigmaPx * sigmaPx - (factor * factor - 1) / 12.0)) / factor;
    cv::GaussianBlur(small, blurred, cv::Size(0, 0), rest, rest, cv::BORDER_REFLECT);
    cv::resize(blurred, out, src.size(), 0, 0, cv::INTER_LINEAR);
    return out;
  };
  std::vector<float> em(n * 3), m(n);
  for (std::size_t p = 0; p < n; ++p) {
    m[p] = maps.channel("mask")[p] >= 0.5f ? 1.0f : 0.0f;
    for (int c = 0; c < 3; ++c) {
      const float a = albedo.at(p, c);
      em[p * 3 + static_cast<std::size_t>(c)] = std::copysign(std::sqrt(std::abs(a)), a) * m[p];
    }
  }
  const cv::Mat emMat(h, w, CV_32FC3, em.data()), mMat(h, w, CV_32F, m.data());
  const auto& sigmas = table->options().gaussianSigmasMm;
  std::vector<cv::Mat> level;
  for (double s : sigmas) {
    if (s / pitch < 0.33) {
      level.push_back(emMat.clone());
      continue;
    }
    cv::Mat den3;
    cv::merge(
        std::vector<cv::Mat>{blur(mMat, s / pitch), blur(mMat, s / pitch), blur(mMat, s / pitch)},
        den3);
    level.push_back(blur(emMat, s / pitch) / cv::max(den3, 1e-6));
  }
  const Spectrum light = resolveLight(o.illuminant, rig, model().grid());
  const Mat3 toSrgb =
      whiteBalanceToSrgb(model(), resolveLight(o.whiteBalance, rig, model().grid()), rig.cat);
  const auto xw = xyzWeights(model(), light);
  const Vec3 white = toSrgb * Vec3(xw.row(0).sum(), xw.row(1).sum(), xw.row(2).sum());
  const Mat3 toView = (o.exposeForWhite ? 1 / white.maxCoeff() : 1.0) * toSrgb;
  Image out = albedo;
  std::vector<float> gw(3 * sigmas.size());
  for (std::size_t p = 0; p < n; ++p) {
    Vec3 xyz(0, 0, 0);
    if (m[p] > 0) {
      table->gaussianWeights(
          model().checkParameters({maps.channel("Cm")[p], maps.channel("betam")[p],
                                   maps.channel("Ch")[p], maps.channel("Che")[p]},
                                  RangePolicy::Clamp),
          gw);
      for (int c = 0; c < 3; ++c) {
        double b = 0;
        for (std::size_t j = 0; j < sigmas.size(); ++j)
          b += gw[static_cast<std::size_t>(c) * sigmas.size() + j] *
               level[j].at<cv::Vec3f>(static_cast<int>(p) / w, static_cast<int>(p) % w)[c];
        xyz[c] = static_cast<float>(std::sqrt(std::abs(albedo.at(p, c))) * b);
      }
    }
    const Vec3 rgb = toView * xyz;
    for (int c = 0; c < 3; ++c) out.at(p, c) = static_cast<float>(rgb[c]);
  }
  return out;
}

}  // namespace

class TestRender : public QObject {
  Q_OBJECT

 private slots:
  void activeSetNnlsMatchesTheSubsetSearch() {
    // Random small problems, some with a negative unconstrained optimum: the same minimum.
    std::mt19937 rng(7);
    std::normal_distribution<double> g;
    for (int trial = 0; trial < 40; ++trial) {
      Eigen::MatrixXd a(12, 6);
      Eigen::VectorXd b(12);
      for (Eigen::Index i = 0; i < a.size(); ++i) a.data()[i] = g(rng);
      for (Eigen::Index i = 0; i < b.size(); ++i) b[i] = g(rng);
      const auto x = nonNegativeLeastSquaresActiveSet(a, b);
      const auto ref = nonNegativeLeastSquares(a, b);
      for (std::size_t j = 0; j < x.size(); ++j) {
        QVERIFY(x[j] >= 0);
        near(x[j], ref[j], 1e-9, "active set against subsets");
      }
    }
  }

  void gaussianShellEnergiesSumToOne() {
    near(gaussianShellEnergy(0.3, 0, INFINITY), 1.0, 1e-15, "whole plane");
    near(gaussianShellEnergy(0.3, 0, 0.3), 1 - std::exp(-0.5), 1e-15, "within one sigma");
    // Extreme widths stay finite: a vanishing Gaussian is all in the first shell.
    near(gaussianShellEnergy(1e-9, 0, 1e-3), 1.0, 1e-15, "tiny sigma");
    near(gaussianShellEnergy(1e6, 0, 1.0), 5e-13, 1e-14, "huge sigma");
  }

  void profileTotalsAreTheAlbedo() {
    // Each node's profile integrated over the plane (to the 8 mm reach) is the closed-form
    // albedo (CIE XYZ under D65), at the corners of the parameter box too.
    const Spectrum d65 = resolveLight("D65", RigProfile{}, model().grid());
    ProfileTableOptions o;
    o.bins = {2, 2, 2, 2};
    o.shells = 32;
    const ProfileTable t = ProfileTable::build(model(), xyzWeights(model(), d65), o);
    QCOMPARE(t.nodes(), std::size_t{16});
    for (std::size_t node = 0; node < t.nodes(); ++node) {
      const auto& s = t.stats()[node];
      for (int c = 0; c < 3; ++c) {
        const double rel = std::abs(s.integrated[c] - s.albedo[c]) / s.albedo[c];
        QVERIFY2(rel < 0.02, qPrintable(QString("node %1 channel %2: profile %3, albedo %4")
                                            .arg(node)
                                            .arg(c)
                                            .arg(s.integrated[c])
                                            .arg(s.albedo[c])));
        QVERIFY2(s.fitError[c] < 0.1, qPrintable(QString::number(s.fitError[c])));
      }
      std::vector<float> shape(3 * 32);
      t.shape(t.parametersAt(node), shape);
      for (int c = 0; c < 3; ++c) {
        double sum = 0;
        for (int k = 0; k < 32; ++k) sum += shape[static_cast<std::size_t>(c * 32 + k)];
        near(sum, 1.0, 1e-5, "shape sums to 1");
      }
    }
    // X (mostly long wavelengths) spreads further than Z (short): the diffusion length grows
    // with wavelength.
    std::vector<float> shape(3 * 32);
    t.shape({0.02, 0.5, 0.05, 0.25}, shape);
    QVERIFY(t.energyWithin(std::span<const float>(shape).subspan(0, 32), 0.5) <
            t.energyWithin(std::span<const float>(shape).subspan(64, 32), 0.5));
  }

  void flatPatchKeepsItsAlbedo() {
    const MapBundle maps = uniformMaps(40, 32, {0.05, 0.7, 0.1, 0.3});
    const Spectrum w57 = resolveLight("W57", RigProfile{}, model().grid());
    const Image albedo = reconstructAlbedo(model(), maps, w57);
    for (ScatteringMethod m :
         {ScatteringMethod::Exact, ScatteringMethod::Gaussians, ScatteringMethod::Homogeneous}) {
      RenderOptions o = quickOptions();
      o.illuminant = "W57";
      o.whiteBalance = "illuminant";  // as the reconstruction, which has no exposure
      o.exposeForWhite = false;
      o.scattering = m;
      const RenderResult r = renderMaps(model(), maps, RigProfile{}, o);
      QCOMPARE(r.image.width, 40);
      for (std::size_t p = 0; p < maps.pixelCount(); ++p)
        for (int c = 0; c < 3; ++c)
          // Homogeneous takes its albedo from a per-light table (interpolation error < 1 %).
          QVERIFY2(std::abs(r.image.at(p, c) - albedo.at(p, c)) <=
                       (m == ScatteringMethod::Homogeneous ? 1e-2 : 2e-6) * albedo.at(p, c) + 1e-7,
                   qPrintable(QString("%1 pixel %2 channel %3: %4 vs %5")
                                  .arg(QString::fromStdString(std::string(scatteringMethodName(m))))
                                  .arg(p)
                                  .arg(c)
                                  .arg(r.image.at(p, c))
                                  .arg(albedo.at(p, c))));
    }
  }

  void homogeneousAlbedoTableFollowsTheModel() {
    // The homogeneous method's tabulated albedo against the model at every texel, over the whole
    // parameter box (the corners included): the table's interpolation error, stated in
    // docs/rendering.md.
    const SkinModelConfig& c = model().config();
    MapBundle maps = MapBundle::create(9, 9 * 9);
    std::size_t i = 0;
    for (int a = 0; a < 9; ++a)
      for (int b = 0; b < 9; ++b)
        for (int d = 0; d < 9; ++d, ++i) {
          auto at = [](const ParameterRange& r, double t) { return r.min + t * (r.max - r.min); };
          maps.channel("Cm")[i] = static_cast<float>(at(c.cm, std::pow(a / 8.0, 3)));
          maps.channel("betam")[i] = static_cast<float>(at(c.betam, b / 8.0));
          maps.channel("Ch")[i] = static_cast<float>(at(c.ch, std::pow(d / 8.0, 3)));
          maps.channel("Che")[i] = static_cast<float>(at(c.che, (a + d) % 9 / 8.0));
          maps.channel("mask")[i] = 1;
        }
    const auto w = xyzWeights(model(), resolveLight("W27", RigProfile{}, model().grid()));
    const Image exact = albedoImage(model(), maps, w);
    const Image table = render_detail::tabulatedAlbedo(model(), maps, w, {});
    double worst = 0;
    for (std::size_t p = 0; p < maps.pixelCount(); ++p)
      for (int ch = 0; ch < 3; ++ch)
        worst = std::max(worst, std::abs(double{table.at(p, ch)} / exact.at(p, ch) - 1));
    qInfo("tabulated albedo: largest relative error %.2e", worst);
    QVERIFY2(worst < 1e-2, qPrintable(QString::number(worst)));
  }

  void warmLightSoftensAnEdgeMoreThanBlue() {
    // A sharp melanin edge: the paper's observation that skin texture softens under warm light.
    MapBundle maps = uniformMaps(120, 9, {0.02, 0.5, 0.06, 0.25}, 0.05);
    for (int y = 0; y < maps.height; ++y)
      for (int x = 60; x < maps.width; ++x)
        maps.channel("Cm")[static_cast<std::size_t>(y * maps.width + x)] = 0.25f;
    double width[2];
    const char* lights[2] = {"W27", "Blue"};
    for (int i = 0; i < 2; ++i) {
      RenderOptions o = quickOptions();
      o.illuminant = lights[i];
      o.scattering = ScatteringMethod::Exact;
      const RenderResult r = renderMaps(model(), maps, RigProfile{}, o);
      width[i] = edgeWidthMm(r.image, 4, 0.05);
      QVERIFY2(std::isfinite(width[i]), lights[i]);
    }
    QVERIFY2(
        width[0] > 1.3 * width[1],
        qPrintable(QString("edge 10-90 %: W27 %1 mm, Blue %2 mm").arg(width[0]).arg(width[1])));
    // Without scattering the edge is one texel wide under both.
    RenderOptions none = quickOptions();
    none.effects.clear();
    none.illuminant = "W27";
    QVERIFY(edgeWidthMm(renderMaps(model(), maps, RigProfile{}, none).image, 4, 0.05) <= 0.05);
  }

  void gaussiansApproximateTheExactGather() {
    MapBundle maps = uniformMaps(48, 48, {0.03, 0.5, 0.05, 0.25}, 0.1);
    for (int y = 0; y < 48; ++y)
      for (int x = 0; x < 48; ++x) {
        const std::size_t p = static_cast<std::size_t>(y * 48 + x);
        maps.channel("Ch")[p] = ((x / 8 + y / 8) % 2) ? 0.2f : 0.02f;      // a blood checkerboard
        maps.channel("Cm")[p] = (x * 7 + y * 3) % 11 == 0 ? 0.2f : 0.03f;  // freckles
      }
    RenderOptions o = quickOptions();
    o.scattering = ScatteringMethod::Exact;
    const Image exact = renderMaps(model(), maps, RigProfile{}, o).image;
    o.scattering = ScatteringMethod::Gaussians;
    const Image gauss = renderMaps(model(), maps, RigProfile{}, o).image;
    const CompareStats s =
        compareImages(exact, InputEncoding::Linear, gauss, InputEncoding::Linear);
    QVERIFY2(s.median < 0.5 && s.max < 3,
             qPrintable(QString("dE00 median %1 max %2").arg(s.median).arg(s.max)));
    // Deterministic: the same render twice is bit-identical.
    const Image again = renderMaps(model(), maps, RigProfile{}, o).image;
    QVERIFY(again.pixels == gauss.pixels);
  }

  void gaussiansMatchTheUnoptimisedBlend() {
    // 64 × 48 at 0.05 mm: the widest Gaussians blur reduced copies (factors 2 and 4), several
    // bands of rows at none. Measured when the blurs moved to bands of 4-channel images and the
    // reduced levels to bilinear sampling: max |Δ| 2.3e-7 relative (float rounding); pinned 1e-5.
    const MapBundle maps = texturedMaps(64, 48, 0.05);
    RenderOptions o = quickOptions();
    o.illuminant = "W27";
    const Image fast = renderMaps(model(), maps, RigProfile{}, o).image;
    const Image ref = gaussiansReference(maps, o);
    double worst = 0;
    for (std::size_t i = 0; i < ref.pixels.size(); ++i)
      worst = std::max(worst,
                       std::abs(fast.pixels[i] - ref.pixels[i]) / (std::abs(ref.pixels[i]) + 1e-6));
    QVERIFY2(worst < 1e-5, qPrintable(QString("max relative difference %1").arg(worst)));
  }

  void homogeneousBuildsOneProfile() {
    // The homogeneous method needs one profile, at the mean parameters: no grid table.
    const MapBundle maps = texturedMaps(48, 48, 0.1);
    RenderOptions o = quickOptions();
    o.profiles.bins = {5, 1, 5, 1};  // a grid no other test builds: a build would show
    o.scattering = ScatteringMethod::Homogeneous;
    const RenderResult r = renderMaps(model(), maps, RigProfile{}, o);
    QCOMPARE(r.counters.profileNodes, std::size_t{1});
    QCOMPARE(r.info["profiles"][0]["nodes"].get<int>(), 1);
    QVERIFY(r.counters.blurs > 0);
    // Still a fair baseline: close to the exact gather on this texture, as the Gaussians are.
    o.scattering = ScatteringMethod::Exact;
    const Image exact = renderMaps(model(), maps, RigProfile{}, o).image;
    const CompareStats s =
        compareImages(exact, InputEncoding::Linear, r.image, InputEncoding::Linear);
    QVERIFY2(s.median < 0.6 && s.max < 4,  // measured 0.31 and 2.5
             qPrintable(QString("dE00 median %1 max %2").arg(s.median).arg(s.max)));
  }

  void diffuseReuseRecomposesOnlyTheSpecular() {
    const MapBundle maps = texturedMaps(40, 32, 0.1);
    RenderOptions o = quickOptions();
    o.effects = {RenderEffect::Subsurface, RenderEffect::Specular, RenderEffect::Shading};
    o.lights = {parseRenderLight("point:-40,30,150"), parseRenderLight("uniform::0.3")};
    o.layers = true;
    const RenderResult first = renderMaps(model(), maps, RigProfile{}, o);
    QVERIFY(first.diffuseLayer);
    QCOMPARE(first.diffuseLayer->size(), maps.pixelCount() * 3);
    for (std::size_t p = 0; p < maps.pixelCount(); ++p)  // the layer is the image's diffuse
      for (int c = 0; c < 3; ++c)
        QCOMPARE(first.image.at(p, 3 + c),
                 (*first.diffuseLayer)[p * 3 + static_cast<std::size_t>(c)]);
    o.specular.roughness = 0.6;
    o.specular.intensity = 2;
    const RenderResult full = renderMaps(model(), maps, RigProfile{}, o);
    o.reuseDiffuse = first.diffuseLayer;
    const RenderResult reused = renderMaps(model(), maps, RigProfile{}, o);
    QCOMPARE(reused.image.pixels.size(), full.image.pixels.size());
    for (std::size_t i = 0; i < full.image.pixels.size(); ++i)
      near(reused.image.pixels[i], full.image.pixels[i], 1e-6, "reused against full");
    QCOMPARE(reused.counters.blurs, std::size_t{0});
    QCOMPARE(reused.counters.profileNodes, std::size_t{0});
    QCOMPARE(reused.counters.gatherTaps, std::size_t{0});
    QVERIFY(!reused.counters.effectsRun.count("sss"));
    QVERIFY(reused.counters.effectsRun.count("specular"));
    QVERIFY(reused.diffuseLayer == first.diffuseLayer);
    QVERIFY(reused.info["reused_diffuse"].get<bool>());
    // A layer of another size names both sizes.
    o.reuseDiffuse = std::make_shared<const std::vector<float>>(10, 0.0f);
    const QString e = errorOf([&] { renderMaps(model(), maps, RigProfile{}, o); });
    QVERIFY2(e.contains("reused diffuse layer has 10 values") && e.contains("40x32 needs 3840"),
             qPrintable(e));
  }

  void effectsNotListedCostNothing() {
    MapBundle maps = uniformMaps(24, 24);
    maps.channels["height"].assign(maps.pixelCount(), 0.0f);
    RenderOptions o = quickOptions();
    o.effects.clear();
    o.exposeForWhite = false;  // as the reconstruction
    o.lights = {parseRenderLight("point:0,0,200")};
    const RenderResult none = renderMaps(model(), maps, RigProfile{}, o);
    QVERIFY(none.counters.effectsRun.empty());
    QCOMPARE(none.counters.effectBufferBytes, std::size_t{0});
    QCOMPARE(none.counters.profileNodes, std::size_t{0});
    QCOMPARE(none.counters.gatherTaps, std::size_t{0});
    QCOMPARE(none.counters.blurs, std::size_t{0});
    QCOMPARE(none.counters.shadowRays, std::size_t{0});
    const Image albedo =
        reconstructAlbedo(model(), maps, resolveLight("d65-metamer", RigProfile{}, model().grid()));
    for (std::size_t i = 0; i < albedo.pixels.size(); ++i)  // no effect: the reconstruction
      near(none.image.pixels[i], albedo.pixels[i], 1e-6 * std::abs(albedo.pixels[i]) + 1e-9,
           "albedo");
    o.effects = {RenderEffect::Specular};
    const RenderResult spec = renderMaps(model(), maps, RigProfile{}, o);
    QCOMPARE(spec.counters.effectsRun.size(), std::size_t{1});
    QCOMPARE(spec.counters.blurs + spec.counters.gatherTaps + spec.counters.shadowRays,
             std::size_t{0});
  }

  void specularIsItsOwnLayer() {
    const MapBundle maps = uniformMaps(33, 33, {}, 1.0);
    RenderOptions o = quickOptions();
    o.effects = {RenderEffect::Specular};
    o.layers = true;
    o.lights = {parseRenderLight("point:0,0,100")};
    const RenderResult r = renderMaps(model(), maps, RigProfile{}, o);
    QCOMPARE(r.image.channels, 9);
    const std::size_t centre = 16 * 33 + 16, corner = 0;
    const double sCentre = r.image.at(centre, 7), sCorner = r.image.at(corner, 7);
    QVERIFY2(sCentre > 3 * sCorner, qPrintable(QString("%1 %2").arg(sCentre).arg(sCorner)));
    for (int c = 0; c < 3; ++c)
      near(r.image.at(centre, c), r.image.at(centre, 3 + c) + r.image.at(centre, 6 + c), 1e-6,
           "sum of layers");
    // Under a uniform sphere a flat surface reflects the lobe's directional albedo: a few % of
    // the light (F0 = 0.028 rising at grazing angles), whatever the roughness.
    o.lights = {RenderLight{}};
    // Single-scattering GGX loses energy as it roughens (no multiple bounces between facets).
    double previous = 1;
    for (double rough : {0.05, 0.35, 1.0}) {
      o.specular.roughness = rough;
      const double s = renderMaps(model(), maps, RigProfile{}, o).image.at(centre, 7);
      QVERIFY2(s > 0.005 && s < 0.06 && s < previous,
               qPrintable(QString("roughness %1: %2").arg(rough).arg(s)));
      previous = s;
    }
  }

  void heightMapCastsShadows() {
    // A 3 mm wall across the middle, lit from low on the left: the right side is shadowed.
    MapBundle maps = uniformMaps(40, 8, {}, 0.2);
    std::vector<float> h(maps.pixelCount(), 0.0f);
    for (int y = 0; y < 8; ++y)
      for (int x = 18; x < 20; ++x) h[static_cast<std::size_t>(y * 40 + x)] = 3.0f;
    RenderOptions o = quickOptions();
    o.effects = {RenderEffect::Shadows};
    o.heightMm = h;
    o.lights = {parseRenderLight("point:-100,0,150")};
    const Image img = renderMaps(model(), maps, RigProfile{}, o).image;
    QVERIFY(img.at(4 * 40 + 22, 1) == 0.0f);  // just behind the wall
    QVERIFY(img.at(4 * 40 + 10, 1) > 0.1f);   // in front of it
    QVERIFY(img.at(4 * 40 + 39, 1) > 0.1f);   // beyond the shadow's length
  }

  void meshRendersLikeTheFlatMaps() {
    // A flat grid mesh under the maps seen head-on: the centre of the view is the centre texel.
    const MapBundle maps = uniformMaps(32, 32, {0.04, 0.6, 0.08, 0.2}, 0.5);
    auto mesh = std::make_shared<Mesh>(
        meshFromHeightMap(std::vector<float>(maps.pixelCount(), 0.0f), 32, 32, 0.5));
    RenderOptions o = quickOptions();
    const Image flat = renderMaps(model(), maps, RigProfile{}, o).image;
    o.mesh = mesh;
    o.camera = frameMesh(*mesh, 0, 0, 64, 64);
    const RenderResult r = renderMaps(model(), maps, RigProfile{}, o);
    QCOMPARE(r.image.width, 64);
    QCOMPARE(r.texture.width, 32);
    const std::size_t centre = 32 * 64 + 32;
    for (int c = 0; c < 3; ++c)
      near(r.image.at(centre, c), flat.at(16 * 32 + 16, c), 1e-3 * flat.at(16 * 32 + 16, c),
           "centre");
  }

  void badGeometryIsAClearError() {
    const MapBundle maps = uniformMaps(16, 16);
    RenderOptions o = quickOptions();
    o.heightMm = std::vector<float>(15 * 16, 0.0f);
    QVERIFY(errorOf([&] {
              renderMaps(model(), maps, RigProfile{}, o);
            }).contains("height map has 240 pixels"));
    o.heightMm.reset();
    o.effects = {RenderEffect::Shadows};
    QVERIFY(errorOf([&] {
              renderMaps(model(), maps, RigProfile{}, o);
            }).contains("shadows need a point light"));
    o.lights = {parseRenderLight("point:0,0,-5")};
    QVERIFY(
        errorOf([&] { renderMaps(model(), maps, RigProfile{}, o); }).contains("above the skin"));
    QVERIFY(errorOf([] { parseRenderLight("point:1,2"); }).contains("point:1,2"));
    QVERIFY(errorOf([] { parseRenderLight("spot:1,2,3"); }).contains("spot:1,2,3"));
    QVERIFY(errorOf([] { parseRenderEffects("sss,glow"); }).contains("glow"));
    QVERIFY(errorOf([] { parseScatteringMethod("fft"); }).contains("fft"));
    // A mesh whose UVs miss the maps altogether.
    QTemporaryDir dir;
    const std::string obj = dir.filePath("off.obj").toStdString();
    {
      Mesh m = meshFromHeightMap(std::vector<float>(4, 0.0f), 2, 2, 1.0);
      for (auto& uv : m.uvs) uv += Eigen::Vector2d(5, 5);
      writeObj(obj, m);
    }
    RenderOptions om = quickOptions();
    om.mesh = std::make_shared<Mesh>(loadObj(obj));
    QVERIFY(
        errorOf([&] { renderMaps(model(), maps, RigProfile{}, om); }).contains("cover no texel"));
  }

  void optionsCheckNamesTheField() {
    // Every options struct validates itself: a bad value per field group names the field and
    // the value; the defaults pass.
    RenderOptions{}.check();
    auto bad = [](auto change, const char* expected) {
      RenderOptions o;
      change(o);
      const QString e = errorOf([&] { o.check(); });
      QVERIFY2(e.contains(expected), qPrintable(e));
    };
    bad([](RenderOptions& o) { o.lights.clear(); }, "at least one light");
    bad([](RenderOptions& o) { o.lights[0].intensity = -1; }, "light intensity");
    bad([](RenderOptions& o) { o.aoStrength = 1.5; }, "ao strength must be within 0..1, got 1.5");
    bad([](RenderOptions& o) { o.pitchMm = -0.1; }, "pixel pitch");
    bad([](RenderOptions& o) { o.effects = {RenderEffect::Shadows}; },
        "shadows need a point light");
    bad([](RenderOptions& o) { o.specular.roughness = 0; }, "specular roughness");
    bad([](RenderOptions& o) { o.specular.intensity = -2; }, "specular intensity");
    bad([](RenderOptions& o) { o.profiles.shells = 2; }, "shells must be within 4..400, got 2");
    bad([](RenderOptions& o) { o.profiles.bins[1] = 0; }, "bins must be within 1..64, got 0");
    bad([](RenderOptions& o) { o.profiles.innerMm = 0; }, "0 < inner < reach");
    bad([](RenderOptions& o) { o.profiles.qSamples = 3; }, "qSamples");
    bad([](RenderOptions& o) { o.profiles.gaussianSigmasMm.clear(); }, "at least one Gaussian");
    bad([](RenderOptions& o) { o.profiles.gaussianSigmasMm[2] = -1; }, "Gaussian widths");
    QVERIFY(errorOf([] { parseSpecularModel("phong"); }).contains("'phong'"));
    QCOMPARE(parseSpecularModel(specularModelName(SpecularModel::BlinnPhong)),
             SpecularModel::BlinnPhong);
    // The render workflow's own fields.
    auto badWorkflow = [](auto change, const char* expected) {
      workflows::RenderWorkflowOptions o;
      o.mapsPath = "maps.exr";
      change(o);
      const QString e = errorOf([&] { o.check(); });
      QVERIFY2(e.contains(expected), qPrintable(e));
    };
    badWorkflow([](workflows::RenderWorkflowOptions& o) { o.mapsPath.clear(); }, "no maps");
    badWorkflow([](workflows::RenderWorkflowOptions& o) { o.illuminants.clear(); }, "illuminants");
    badWorkflow(
        [](workflows::RenderWorkflowOptions& o) {
          o.heightPath = "h.exr";
          o.meshPath = "m.obj";
        },
        "two geometries");
    badWorkflow([](workflows::RenderWorkflowOptions& o) { o.meshUnitMm = 0; }, "meshUnitMm");
    badWorkflow([](workflows::RenderWorkflowOptions& o) { o.viewYawDeg = NAN; }, "view angles");
    badWorkflow([](workflows::RenderWorkflowOptions& o) { o.viewWidth = 8; }, "view size 8x1024");
    badWorkflow([](workflows::RenderWorkflowOptions& o) { o.render.aoStrength = 3; },
                "ao strength");
  }

  void workflowRendersEachIlluminantSideBySide() {
    const MapBundle maps = uniformMaps(16, 12);
    workflows::RenderWorkflowOptions o;
    o.maps = std::make_shared<const MapBundle>(maps);
    o.model = &model();
    o.render = quickOptions();
    o.illuminants = {"W27", "Blue"};
    const auto r = workflows::renderWorkflow(RigProfile{}, o);
    QCOMPARE(r.renders.size(), std::size_t{2});
    QCOMPARE(r.image.width, 2 * 16 + 4);
    QCOMPARE(r.image.height, 12);
    QCOMPARE(QString::fromStdString(r.metadata["format"]), QString("skinstudio-render"));
    QVERIFY(r.metadata["inputs_sha256"].empty());  // maps in memory: no file to hash
    // The same render as renderMaps directly.
    RenderOptions direct = quickOptions();
    direct.illuminant = "Blue";
    const RenderResult one = renderMaps(model(), maps, RigProfile{}, direct);
    QVERIFY(one.image.pixels == r.renders[1].image.pixels);
  }

  void cancelStopsTheRender() {
    const MapBundle maps = uniformMaps(64, 64);
    CancelToken token;
    token.cancel();
    JobContext ctx;
    ctx.cancel = &token;
    RenderOptions o = quickOptions();
    o.profiles.bins = {4, 1, 4, 1};  // not the cached table: the build notices the token
    bool cancelled = false;
    try {
      renderMaps(model(), maps, RigProfile{}, o, ctx);
    } catch (const Cancelled&) {
      cancelled = true;
    }
    QVERIFY(cancelled);
  }
};

QTEST_GUILESS_MAIN(TestRender)
#include "test_render.moc"
