// The capture simulator: deterministic subjects, the scene schema's errors, each effect's
// statistics, counters that show an absent effect costs nothing, and the end-to-end round trip
// through the fit.
#include <QTemporaryDir>
#include <QTest>
#include <cmath>
#include <numeric>

#include "core/fit/fit.h"
#include "core/lut/lut.h"
#include "core/sim/sim_output.h"
#include "core/workflows/simulate_workflow.h"
#include "tests/test_support.h"

using namespace skin;
using skin::test::errorOf;
using skin::test::near;

namespace {

const SkinModel& model() {
  static const SkinModel m;
  return m;
}

// A flat subject: one parameter set everywhere (maps, normals facing the camera, flat height).
MapBundle flatSubject(int w, int h, SkinParameters p = {}) {
  MapBundle m = MapBundle::create(w, h);
  for (const char* extra : {"height", "normal_x", "normal_y"})
    m.channels[extra].assign(m.pixelCount(), 0.0f);
  m.channels["normal_z"].assign(m.pixelCount(), 1.0f);
  for (std::size_t i = 0; i < m.pixelCount(); ++i) {
    m.channel("Cm")[i] = static_cast<float>(p.cm);
    m.channel("betam")[i] = static_cast<float>(p.betam);
    m.channel("Ch")[i] = static_cast<float>(p.ch);
    m.channel("Che")[i] = static_cast<float>(p.che);
    m.channel("Che_total")[i] = static_cast<float>(p.cheAbsolute());
    m.channel("mask")[i] = 1;
  }
  m.metadata["pixel_mm"] = 0.2;
  return m;
}

Scene sceneWith(std::initializer_list<Effect> effects, const std::string& lighting = "D65") {
  Scene s;
  s.lighting = lighting;
  s.renderMethod = "exact";
  for (Effect e : effects) s.effects.insert(e);
  return s;
}

}  // namespace

class TestSim : public QObject {
  Q_OBJECT

 private slots:
  void subjectsAreSeededAndPlausible() {
    SubjectSpec s;
    s.width = s.height = 96;
    const MapBundle a = makeSubject(s), b = makeSubject(s);
    QVERIFY(a.channels == b.channels);  // same seed, same maps
    s.seed = 2;
    QVERIFY(makeSubject(s).channel("Cm") != a.channel("Cm"));
    const auto& mask = a.channel("mask");
    QCOMPARE(mask[0], 0.0f);             // the corner is background
    QCOMPARE(mask[48 * 96 + 48], 1.0f);  // the centre is skin
    for (std::size_t p = 0; p < a.pixelCount(); ++p) {
      if (mask[p] < 0.5f) continue;
      QVERIFY(a.channel("Cm")[p] >= 0.002f && a.channel("Cm")[p] <= 0.5f);
      QVERIFY(a.channel("Ch")[p] >= 0.003f && a.channel("Ch")[p] <= 0.32f);
      QVERIFY(std::abs(a.channel("normal_z")[p]) <= 1.0f);
    }
    // Lips (lower centre) carry more blood than the forehead (upper centre).
    QVERIFY(a.channel("Ch")[77 * 96 + 48] > 1.5f * a.channel("Ch")[20 * 96 + 48]);
    // Darker types carry more melanin.
    s.skinType = 6;
    const MapBundle dark = makeSubject(s);
    QVERIFY(dark.channel("Cm")[48 * 96 + 48] > 5 * a.channel("Cm")[48 * 96 + 48]);
    SubjectSpec p;
    p.kind = "patch";
    p.width = p.height = 80;
    p.vein = p.tattoo = true;
    const MapBundle patch = makeSubject(p);
    QVERIFY(patch.channels.count("vein") && patch.channels.count("tattoo"));
    QVERIFY(*std::max_element(patch.channel("vein").begin(), patch.channel("vein").end()) > 0.9f);
    // A non-square patch keeps square pixels: the tattoo ring is round.
    SubjectSpec wide = p;
    wide.width = 96;
    wide.height = 64;
    const MapBundle w = makeSubject(wide);
    int xMin = 96, xMax = -1, yMin = 64, yMax = -1;
    for (int y = 0; y < 64; ++y)
      for (int x = 0; x < 96; ++x)
        if (w.channel("tattoo")[static_cast<std::size_t>(y * 96 + x)] > 0.5f) {
          xMin = std::min(xMin, x), xMax = std::max(xMax, x);
          yMin = std::min(yMin, y), yMax = std::max(yMax, y);
        }
    QVERIFY(xMax > xMin);
    QVERIFY(std::abs((xMax - xMin) - (yMax - yMin)) <= 1);
    // maps:FILE, relative to the scene file's folder.
    QTemporaryDir dir;
    writeMapBundle(dir.filePath("subject.exr").toStdString(), patch);
    const Scene fromFile = Scene::fromJson({{"subject", {{"kind", "maps:subject.exr"}}}}, "s.json",
                                           dir.path().toStdString());
    QVERIFY(makeSubject(fromFile.subject).channel("Cm") == patch.channel("Cm"));
    QVERIFY(errorOf([] { parseSubject("statue"); }).contains("statue"));
    QVERIFY(errorOf([] { skinTypeRange(7); }).contains("skin type 7"));
    SubjectSpec tiny;
    tiny.width = 4;
    QVERIFY(errorOf([&] { makeSubject(tiny); }).contains("4x512"));
  }

  void sceneErrorsNameTheKey() {
    const nlohmann::json good = {{"subject", {{"kind", "patch"}, {"size", {64, 48}}}},
                                 {"effects", {"noise", "vignetting"}},
                                 {"camera", {{"bit_depth", 12}}}};
    const Scene s = Scene::fromJson(good, "s.json");
    QCOMPARE(s.subject.width, 64);
    QVERIFY(s.has(Effect::Noise) && s.has(Effect::Vignetting) && !s.has(Effect::Subsurface));
    QVERIFY(Scene::fromJson(s.toJson()).toJson() == s.toJson());  // round trip
    auto err = [](nlohmann::json j) { return errorOf([&] { Scene::fromJson(j, "s.json"); }); };
    QVERIFY(err({{"effects", {"bloom"}}}).contains("'bloom'"));
    QVERIFY(err({{"effects", {"bloom"}}}).contains("s.json: 'effects'"));
    QVERIFY(err({{"colour", 1}}).contains("'colour' is not a scene key"));
    QVERIFY(err({{"camera", {{"bit_depth", 20}}}}).contains("'camera.bit_depth' = 20"));
    QVERIFY(err({{"camera", {{"format", "bmp"}}}}).contains("camera.format"));
    QVERIFY(err({{"subject", {{"size", {10}}}}}).contains("subject.size"));
    QVERIFY(err({{"render", {{"method", "fast"}}}}).contains("render.method"));
    QVERIFY(err({{"version", 2}}).contains("version"));
    QVERIFY(
        err({{"camera", {{"bitdepth", 12}}}}).contains("'camera.bitdepth' is not a camera key"));
    QVERIFY(err({{"camera", {{"bit_depth", 12.5}}}}).contains("must be an integer"));
    QVERIFY(err({{"subject", {{"vein", "yes"}}}}).contains("'subject.vein' must be true or false"));
    QVERIFY(err({{"render", {{"lut_bins", {512, 512, 512, 4}}}}}).contains("at most 4e6"));
    QVERIFY(err({{"subject", {{"size", {12, 12}}}}, {"effects", {"colorchecker"}}})
                .contains("16 x 16"));
    QVERIFY(!errorOf([] { Scene::load("/nonexistent/scene.json"); }).isEmpty());
  }

  void noEffectsComputeNoEffects() {
    const MapBundle subject = flatSubject(24, 16);
    const SimResult r = simulate(sceneWith({}), model(), subject);
    QVERIFY(r.counters.effectsRun.empty() && r.counters.effectPixels.empty());
    QCOMPARE(r.counters.effectBufferBytes + r.counters.blurs + r.counters.noiseDraws,
             std::size_t{0});
    QCOMPARE(r.counters.spectralEvaluations, subject.pixelCount());  // exact: one per pixel
    QCOMPARE(r.shots.size(), std::size_t{1});
    // A flat subject renders flat, and below the white level.
    const float g = r.shots[0].image.at(0, 1);
    for (std::size_t p = 0; p < subject.pixelCount(); ++p) QCOMPARE(r.shots[0].image.at(p, 1), g);
    QVERIFY(g > 0.05f && g < 0.8f);
    // The capture pair: two shots; the mixed one has more blue.
    Scene pair = sceneWith({}, "capture-pair");
    const SimResult two = simulate(pair, model(), subject);
    QCOMPARE(two.shots.size(), std::size_t{2});
    QVERIFY(two.shots[1].image.at(0, 2) > two.shots[0].image.at(0, 2));
  }

  void renderLutMatchesExact() {
    SubjectSpec s;
    s.width = s.height = 48;
    const MapBundle subject = makeSubject(s);
    Scene exact = sceneWith({}, "capture-pair"), lut = exact;
    lut.renderMethod = "lut";
    const SimResult a = simulate(exact, model(), subject), b = simulate(lut, model(), subject);
    double worst = 0;
    for (std::size_t l = 0; l < 2; ++l)
      for (std::size_t i = 0; i < a.shots[l].image.pixels.size(); ++i)
        worst = std::max<double>(worst,
                                 std::abs(a.shots[l].image.pixels[i] - b.shots[l].image.pixels[i]));
    QVERIFY2(worst < 0.01, qPrintable(QString::number(worst)));
    QVERIFY(b.counters.spectralEvaluations == 64u * 10 * 64 * 4);  // the LUT's entries only
  }

  void noiseMatchesPoissonGaussian() {
    Scene s = sceneWith({Effect::Noise});
    s.camera.fullWellElectrons = 2000;
    s.camera.readNoiseElectrons = 5;
    const MapBundle subject = flatSubject(128, 128);
    const SimResult clean = simulate(sceneWith({}), model(), subject);
    const SimResult noisy = simulate(s, model(), subject);
    QCOMPARE(noisy.counters.effectsRun.at("noise"), 1);
    QCOMPARE(noisy.counters.effectsRun.size(), std::size_t{1});
    for (int c = 0; c < 3; ++c) {
      const double v = clean.shots[0].image.at(0, c);
      double mean = 0, var = 0;
      const auto& px = noisy.shots[0].image;
      for (std::size_t p = 0; p < px.pixelCount(); ++p) mean += px.at(p, c);
      mean /= static_cast<double>(px.pixelCount());
      for (std::size_t p = 0; p < px.pixelCount(); ++p) var += std::pow(px.at(p, c) - mean, 2);
      var /= static_cast<double>(px.pixelCount() - 1);
      const double expected = v / 2000 + std::pow(5.0 / 2000, 2);
      CHECKED(near(mean, v, 4 * std::sqrt(expected / 16384), "noise mean"));
      CHECKED(near(var / expected, 1.0, 0.06, "variance / model"));  // ±3σ for 16384 samples
    }
    // Deterministic: the same seed gives the same bytes, on one thread too; another seed not.
    QVERIFY(simulate(s, model(), subject).shots[0].image.pixels == noisy.shots[0].image.pixels);
    JobContext oneThread;
    oneThread.threads = 1;
    QVERIFY(simulate(s, model(), subject, oneThread).shots[0].image.pixels ==
            noisy.shots[0].image.pixels);
    s.noiseSeed = 2;
    QVERIFY(simulate(s, model(), subject).shots[0].image.pixels != noisy.shots[0].image.pixels);
    // A few electrons per pixel (the exact Poisson branch), and black pixels that stay black
    // without read noise.
    Scene dim = sceneWith({Effect::Noise});
    dim.camera.fullWellElectrons = 20;
    dim.camera.readNoiseElectrons = 0;
    MapBundle half = subject;
    for (std::size_t p = 0; p < half.pixelCount() / 2; ++p) half.channel("mask")[p] = 0;
    const SimResult few = simulate(dim, model(), half);
    const SimResult fewClean = simulate(sceneWith({}), model(), half);
    double mean = 0, var = 0;
    const std::size_t lit = half.pixelCount() - half.pixelCount() / 2;
    for (std::size_t p = 0; p < half.pixelCount(); ++p) {
      if (p < half.pixelCount() / 2) {
        QCOMPARE(few.shots[0].image.at(p, 1), 0.0f);
        continue;
      }
      const double e = few.shots[0].image.at(p, 1) * 20;
      QCOMPARE(e, std::round(e));  // whole electrons
      mean += e;
    }
    mean /= static_cast<double>(lit);
    for (std::size_t p = half.pixelCount() / 2; p < half.pixelCount(); ++p)
      var += std::pow(few.shots[0].image.at(p, 1) * 20 - mean, 2);
    var /= static_cast<double>(lit - 1);
    const double expected = fewClean.shots[0].image.at(half.pixelCount() - 1, 1) * 20;
    CHECKED(near(mean, expected, 4 * std::sqrt(expected / lit), "Poisson mean"));
    CHECKED(near(var / expected, 1.0, 0.08, "Poisson variance / mean"));
  }

  void vignettingClippingResponseQuantisation() {
    const MapBundle subject = flatSubject(101, 101);
    Scene v = sceneWith({Effect::Vignetting});
    v.camera.vignetting = 0.5;
    const SimResult clean = simulate(sceneWith({}), model(), subject);
    const SimResult vig = simulate(v, model(), subject);
    const double centre = vig.shots[0].image.at(50 * 101 + 50, 1) / clean.shots[0].image.at(0, 1);
    const double corner = vig.shots[0].image.at(0, 1) / clean.shots[0].image.at(0, 1);
    CHECKED(near(centre, 1.0, 1e-6, "centre"));
    CHECKED(near(
        corner, 1 / std::pow(1 + 0.5 * std::pow(std::hypot(50, 50) / std::hypot(50.5, 50.5), 2), 2),
        1e-4, "corner"));

    Scene bright = sceneWith({Effect::Clipping});
    bright.camera.whiteLevel = 1.0;
    const SimResult brightClean = simulate(sceneWith({}), model(), subject);
    SimResult clipped = simulate(bright, model(), subject);
    QCOMPARE(clipped.shots[0].clippedPixels, std::size_t{0});  // skin stays below a white's level
    bright.camera.whiteLevel = 8;                              // overexposed three stops
    clipped = simulate(bright, model(), subject);
    QCOMPARE(clipped.shots[0].clippedPixels, subject.pixelCount());
    QVERIFY(*std::max_element(clipped.shots[0].image.pixels.begin(),
                              clipped.shots[0].image.pixels.end()) == 1.0f);

    Scene resp = sceneWith({Effect::Response});
    resp.camera.gamma = {2.2, 2.0, 1.8};
    resp.camera.whiteBalance = {1.5, 1.0, 1.2};
    const SimResult encoded = simulate(resp, model(), subject);
    for (int c = 0; c < 3; ++c)
      CHECKED(near(encoded.shots[0].image.at(0, c),
                   std::pow(resp.camera.whiteBalance[c] * brightClean.shots[0].image.at(0, c),
                            resp.camera.gamma[c]),
                   1e-6, "gamma"));

    Scene q = sceneWith({Effect::Quantisation});
    q.camera.bitDepth = 8;
    const SimResult quant = simulate(q, model(), subject);
    for (float x : quant.shots[0].image.pixels)
      QVERIFY(std::abs(x * 255 - std::round(x * 255)) < 1e-3);
  }

  void blursChartShadingAndSpecular() {
    SubjectSpec spec;
    spec.width = spec.height = 96;
    const MapBundle face = makeSubject(spec);
    const SimResult clean = simulate(sceneWith({}), model(), face);
    auto sum = [](const Image& img, int c) {
      double s = 0;
      for (std::size_t p = 0; p < img.pixelCount(); ++p) s += img.at(p, c);
      return s;
    };
    auto roughness = [](const Image& img, int c) {  // mean squared horizontal difference
      double s = 0;
      for (int y = 0; y < img.height; ++y)
        for (int x = 1; x < img.width; ++x) {
          const std::size_t p = static_cast<std::size_t>(y * img.width + x);
          s += std::pow(img.at(p, c) - img.at(p - 1, c), 2);
        }
      return s;
    };
    // Subsurface light stays in the skin: the face's rim keeps its brightness.
    {
      const SimResult r = simulate(sceneWith({Effect::Subsurface}), model(), face);
      double rimBefore = 0, rimAfter = 0, skinBefore = 0, skinAfter = 0;
      const auto& mask = face.channel("mask");
      for (int y = 1; y < 95; ++y)
        for (int x = 1; x < 95; ++x) {
          const std::size_t p = static_cast<std::size_t>(y * 96 + x);
          if (mask[p] < 0.5f) {
            QCOMPARE(r.shots[0].image.at(p, 0), 0.0f);  // no glow into the background
            continue;
          }
          skinBefore += clean.shots[0].image.at(p, 0);
          skinAfter += r.shots[0].image.at(p, 0);
          if (mask[p - 1] < 0.5f || mask[p + 1] < 0.5f) {
            rimBefore += clean.shots[0].image.at(p, 0);
            rimAfter += r.shots[0].image.at(p, 0);
          }
        }
      CHECKED(near(rimAfter / rimBefore, 1.0, 0.05, "rim brightness"));
      CHECKED(near(skinAfter / skinBefore, 1.0, 0.02, "skin energy"));
    }
    for (Effect blur : {Effect::Subsurface, Effect::Defocus}) {
      const SimResult r = simulate(sceneWith({blur}), model(), face);
      for (int c = 0; c < 3; ++c) {
        CHECKED(near(sum(r.shots[0].image, c) / sum(clean.shots[0].image, c), 1.0, 0.02,
                     "energy kept"));
        QVERIFY(roughness(r.shots[0].image, c) < roughness(clean.shots[0].image, c));
      }
    }
    // Subsurface scattering blurs red (deeper, longer paths) more than blue.
    const SimResult sss = simulate(sceneWith({Effect::Subsurface}), model(), face);
    QVERIFY(roughness(sss.shots[0].image, 0) / roughness(clean.shots[0].image, 0) <
            roughness(sss.shots[0].image, 2) / roughness(clean.shots[0].image, 2));
    QVERIFY(sss.counters.effectBufferBytes > 0);
    // In a capture pair the blue LED's own light is blurred less than the broadband red.
    const SimResult pairClean = simulate(sceneWith({}, "capture-pair"), model(), face);
    const SimResult pairSss =
        simulate(sceneWith({Effect::Subsurface}, "capture-pair"), model(), face);
    auto blueOnly = [](const SimResult& r) {
      Image img = r.shots[1].image;
      for (std::size_t i = 0; i < img.pixels.size(); ++i)
        img.pixels[i] -= r.shots[0].image.pixels[i];
      return img;
    };
    QVERIFY(roughness(blueOnly(pairSss), 2) / roughness(blueOnly(pairClean), 2) >
            roughness(pairSss.shots[0].image, 0) / roughness(pairClean.shots[0].image, 0));

    const SimResult chart = simulate(sceneWith({Effect::ColorChecker}), model(), face);
    QVERIFY(chart.chart.is_object());
    const int x0 = chart.chart["x"], y0 = chart.chart["y"], cell = chart.chart["cell"];
    const auto at = [&](int i, int c) {
      const int x = x0 + (i % 6) * cell + cell / 2, y = y0 + (i / 6) * cell + cell / 2;
      return chart.shots[0].image.at(static_cast<std::size_t>(y * 96 + x), c);
    };
    QVERIFY(at(18, 1) > 4 * at(23, 1));  // white patch far above black
    QVERIFY(at(14, 0) > at(14, 2));      // red patch: more red than blue
    QCOMPARE(chart.truth.channel("mask")[static_cast<std::size_t>((y0 + 1) * 96 + x0 + 1)], 0.0f);

    const SimResult shaded = simulate(sceneWith({Effect::Shading}), model(), face);
    const SimResult shiny = simulate(sceneWith({Effect::Specular}), model(), face);
    const SimResult occluded = simulate(sceneWith({Effect::AmbientOcclusion}), model(), face);
    std::size_t darker = 0, brighter = 0, occludedPixels = 0;
    for (std::size_t p = 0; p < face.pixelCount(); ++p) {
      const float c0 = clean.shots[0].image.at(p, 1);
      QVERIFY(shaded.shots[0].image.at(p, 1) <= c0);
      QVERIFY(shiny.shots[0].image.at(p, 1) >= c0);
      QVERIFY(occluded.shots[0].image.at(p, 1) <= c0 + 1e-7f);
      darker += shaded.shots[0].image.at(p, 1) < 0.9f * c0;
      brighter += shiny.shots[0].image.at(p, 1) > c0 + 1e-4f;
      occludedPixels += occluded.shots[0].image.at(p, 1) < 0.99f * c0;
    }
    QVERIFY2(darker > 500, qPrintable(QString::number(darker)));  // the face's sloping sides
    QVERIFY(brighter > 3000);      // every skin pixel reflects some specular light
    QVERIFY(occludedPixels > 20);  // pores, and the nose's surroundings
    // The face's edge turns away from the camera: darker than its centre relative to clean.
    const std::size_t edge = 48 * 96 + 13, centre = 48 * 96 + 48;
    QVERIFY(shaded.shots[0].image.at(edge, 1) / clean.shots[0].image.at(edge, 1) <
            shaded.shots[0].image.at(centre, 1) / clean.shots[0].image.at(centre, 1));
    QVERIFY(errorOf([&] {
              simulate(sceneWith({Effect::Shading}), model(), MapBundle::create(8, 8));
            }).contains("normal_z"));
  }

  // The chart shot is asked for by chart_shot, not by the colorchecker effect: a scene with no
  // effects runs none, with or without a chart shot, and has a chart only when it asks.
  void noEffectsMeansNoEffectRun() {
    Scene s =
        Scene::fromJson({{"subject", {{"size", {32, 32}}}}, {"effects", nlohmann::json::array()}});
    const SimResult plain = simulate(s, model());
    QCOMPARE(plain.shots.size(), std::size_t{2});
    QVERIFY(plain.chart.is_null() && plain.chartShot.is_null());
    QVERIFY(plain.counters.effectsRun.empty() && plain.counters.effectPixels.empty());
    QCOMPARE(plain.counters.tabulatedModels, std::size_t{1});  // the render LUT needs one
    s.chartShot = true;
    const SimResult withChart = simulate(s, model());
    QCOMPARE(withChart.shots.size(), std::size_t{3});
    QVERIFY(withChart.chartShot.is_object());
    QVERIFY(withChart.chart.is_null());  // the subject's shots carry no chart
    QVERIFY2(withChart.counters.effectsRun.empty(),
             withChart.counters.toJson()["effects_run"].dump().c_str());
    QVERIFY(withChart.counters.effectPixels.empty() && withChart.counters.chartShotPixels > 0);
    QCOMPARE(withChart.counters.tabulatedModels, std::size_t{1});  // the chart shot built none
  }

  // Each effect's counters move when it is asked for, and no other effect's do; strength zero
  // moves none.
  void countersMoveOnlyForWhatRuns() {
    SubjectSpec spec;
    spec.width = spec.height = 48;
    const MapBundle face = makeSubject(spec);
    const std::size_t n = face.pixelCount();
    for (Effect e : effectOrder()) {
      const std::string name(effectName(e));
      const SimCounters c = simulate(sceneWith({e}, "capture-pair"), model(), face).counters;
      QVERIFY2((c.effectsRun == std::map<std::string, int>{{name, 2}}), name.c_str());
      QVERIFY2(c.effectPixels.size() == 1 && c.effectPixels.at(name) > 0 &&
                   c.effectPixels.at(name) <= 2 * n,
               name.c_str());
      // sss: 3 channels x (2 kernels over the shot and the mask) a shot; defocus: 1 a shot.
      QCOMPARE(c.blurs, e == Effect::Subsurface ? 24u : e == Effect::Defocus ? 2u : 0u);
      QCOMPARE(c.noiseDraws > 0, e == Effect::Noise);
      if (e == Effect::Noise) QVERIFY(c.noiseDraws >= 6 * n && c.noiseDraws <= 12 * n);
      QCOMPARE(c.tabulatedModels, std::size_t{1});
      QCOMPARE(c.chartShotPixels, std::size_t{0});
    }
    // An effect whose strength is zero is skipped (counts as not run) and changes nothing.
    const SimResult clean = simulate(sceneWith({}), model(), face);
    const std::pair<Effect, void (*)(SceneCamera&)> zero[] = {
        {Effect::Specular, [](SceneCamera& c) { c.specularLeak = 0; }},
        {Effect::AmbientOcclusion, [](SceneCamera& c) { c.aoStrength = 0; }},
        {Effect::Vignetting, [](SceneCamera& c) { c.vignetting = 0; }},
        {Effect::Defocus, [](SceneCamera& c) { c.defocusSigmaPx = 0; }}};
    for (const auto& [effect, setZero] : zero) {
      Scene s = sceneWith({effect});
      setZero(s.camera);
      const SimResult r = simulate(s, model(), face);
      const std::string name(effectName(effect));
      QVERIFY2(!r.counters.effectsRun.count(name), name.c_str());
      QVERIFY2(r.counters.effectPixels.empty() && r.counters.blurs == 0, name.c_str());
      QVERIFY2(r.shots[0].image.pixels == clean.shots[0].image.pixels, name.c_str());
    }
  }

  // One tabulated model per simulation (its LUT, pixels and chart shot share it), and none
  // where no pixel needs one: a frame without skin, a chart series.
  void tabulatedModelOnlyWhenNeeded() {
    Scene s = sceneWith({}, "capture-pair");
    s.subject.width = s.subject.height = 32;
    s.chartShot = true;
    for (const char* method : {"lut", "exact"}) {
      s.renderMethod = method;
      QCOMPARE(simulate(s, model()).counters.tabulatedModels, std::size_t{1});
    }
    s.subject = parseSubject("patch");
    s.subject.width = s.subject.height = 48;
    s.subject.vein = s.subject.tattoo = true;
    s.renderMethod = "lut";
    const SimResult foreign = simulate(s, model());
    QCOMPARE(foreign.counters.tabulatedModels, std::size_t{1});
    QVERIFY(foreign.counters.spectralEvaluations > 64u * 10 * 64 * 4);  // vein pixels: exact
    for (const char* method : {"lut", "exact"}) {
      Scene chart = sceneWith({Effect::ColorChecker});
      chart.renderMethod = method;
      const SimCounters c = simulate(chart, model(), MapBundle::create(48, 32)).counters;
      QCOMPARE(c.tabulatedModels + c.spectralEvaluations, std::size_t{0});
      QCOMPARE(c.effectsRun.at("colorchecker"), 1);
    }
    QTemporaryDir dir;
    ChartSeriesSpec series;
    series.width = 48;
    series.height = 32;
    series.leds = {"W57", "Red"};
    series.intensities = {1, 0.5};
    const nlohmann::json m = writeChartSeries(dir.filePath("cs").toStdString(), series, model());
    QCOMPARE(m["counters"]["tabulated_models_built"].get<int>(), 0);
    QCOMPARE(m["counters"]["effects_run"]["colorchecker"].get<int>(), 4);
  }

  void writesANewFolderOnly() {
    QTemporaryDir tmp;
    const std::filesystem::path dir = tmp.filePath("sim").toStdString();
    Scene s = sceneWith({Effect::Noise, Effect::Clipping}, "capture-pair");
    s.subject.width = s.subject.height = 32;
    s.camera.format = "png";
    const SimResult r = simulate(s, model());
    const nlohmann::json m = writeSimulation(dir, s, r);
    QCOMPARE(m["files"].size(), std::size_t{3});
    QCOMPARE(m["counters"]["effects_run"]["noise"].get<int>(), 2);
    QCOMPARE(m["counters"]["noise_draws"].get<std::size_t>(), r.counters.noiseDraws);
    QCOMPARE(m["counters"]["tabulated_models_built"].get<int>(), 1);
    for (const auto& f : m["files"])
      QVERIFY(std::filesystem::exists(dir / f["file"].get<std::string>()));
    QVERIFY(std::filesystem::exists(dir / "manifest.json"));
    const MapBundle truth = readMapBundle(dir / "truth.exr");
    QVERIFY(truth.channel("Cm") == r.truth.channel("Cm"));
    QVERIFY(errorOf([&] { writeSimulation(dir, s, r); }).contains("already exists"));
    QVERIFY(errorOf([&] {
              writeSimulation(tmp.filePath("no/such/sim").toStdString(), s, r);
            }).contains("no such folder"));
    // With a chart shot: the chart alone under the broadband light, through the sensor effects.
    s.chartShot = true;
    const SimResult withChart = simulate(s, model());
    QCOMPARE(withChart.shots.size(), std::size_t{3});
    QCOMPARE(withChart.shots[2].name, std::string("chart"));
    QVERIFY(withChart.chartShot.is_object());
    QCOMPARE(withChart.counters.effectsRun.at("noise"), 3);  // two shots and the chart
    QVERIFY(!withChart.counters.effectsRun.count("sss"));
    const int cx = withChart.chartShot["x"], cy = withChart.chartShot["y"],
              cell = withChart.chartShot["cell"];
    const auto centreOf = [&](int i) {
      return withChart.shots[2].image.at(
          static_cast<std::size_t>((cy + (i / 6) * cell + cell / 2) * 32 + cx + (i % 6) * cell +
                                   cell / 2),
          1);
    };
    QVERIFY(centreOf(18) > 3 * centreOf(23));  // white above black, through the noise
    const nlohmann::json m2 = writeSimulation(tmp.filePath("sim2").toStdString(), s, withChart);
    QCOMPARE(m2["files"].size(), std::size_t{4});
    QVERIFY(!m2["counters"]["effects_run"].contains("colorchecker"));
    QVERIFY(m2["counters"]["chart_shot_pixels"].get<std::size_t>() > 0);
  }

  void optionsCheckNamesTheField() {
    // Each struct's check() names the field and the bad value; the defaults pass.
    Scene{}.check();
    ChartSeriesSpec{}.check();
    auto bad = [](auto change, const char* expected) {
      Scene s;
      change(s);
      const QString e = errorOf([&] { s.check(); });
      QVERIFY2(e.contains(expected), qPrintable(e));
    };
    bad([](Scene& s) { s.subject.kind = "cube"; }, "subject.kind = 'cube'");
    bad([](Scene& s) { s.subject.width = 0; }, "subject.width = 0");
    bad([](Scene& s) { s.subject.skinType = 7; }, "subject.skin_type = 7");
    bad([](Scene& s) { s.camera.whiteLevel = 9; }, "camera.white_level = 9");
    bad([](Scene& s) { s.camera.fullWellElectrons = 1; }, "camera.full_well_electrons = 1");
    bad([](Scene& s) { s.camera.readNoiseElectrons = -1; }, "camera.read_noise_electrons = -1");
    bad([](Scene& s) { s.camera.gamma[1] = 20; }, "camera.gamma[1] = 20");
    bad([](Scene& s) { s.camera.whiteBalance[2] = 0; }, "camera.white_balance[2] = 0");
    bad([](Scene& s) { s.camera.bitDepth = 4; }, "camera.bit_depth = 4");
    bad([](Scene& s) { s.camera.vignetting = 11; }, "camera.vignetting = 11");
    bad([](Scene& s) { s.camera.defocusSigmaPx = -1; }, "camera.defocus_sigma_px = -1");
    bad([](Scene& s) { s.camera.specularLeak = 2; }, "camera.specular_leak = 2");
    bad([](Scene& s) { s.camera.aoStrength = 2; }, "camera.ao_strength = 2");
    bad([](Scene& s) { s.camera.format = "bmp"; }, "camera.format = 'bmp'");
    bad([](Scene& s) { s.renderMethod = "fast"; }, "render.method = 'fast'");
    bad([](Scene& s) { s.renderLutBins[0] = 1; }, "render.lut_bins = 1");
    bad(
        [](Scene& s) {
          s.chartShot = true;
          s.subject.width = 8;
        },
        "at least 16 x 16");
    auto badSeries = [](auto change, const char* expected) {
      ChartSeriesSpec c;
      change(c);
      const QString e = errorOf([&] { c.check(); });
      QVERIFY2(e.contains(expected), qPrintable(e));
    };
    badSeries([](ChartSeriesSpec& c) { c.width = 8; }, "size 8x320");
    badSeries([](ChartSeriesSpec& c) { c.leds.clear(); }, "at least one LED");
    badSeries([](ChartSeriesSpec& c) { c.leds = {"UV"}; }, "no LED named 'UV'");
    badSeries([](ChartSeriesSpec& c) { c.intensities = {2}; }, "drive level 2");
    badSeries([](ChartSeriesSpec& c) { c.alpha = {{"W27", -1}}; }, "W27=-1");
    badSeries([](ChartSeriesSpec& c) { c.scene.camera.bitDepth = 40; }, "camera.bit_depth = 40");
    // The workflows' outputs: a new folder, named.
    QTemporaryDir dir;
    workflows::SimulateOptions so;
    QVERIFY(errorOf([&] { so.check(); }).contains("no output folder"));
    so.output = dir.path().toStdString();
    QVERIFY(errorOf([&] { so.check(); }).contains("already exists"));
    workflows::ChartSeriesOptions co;
    co.output = dir.path().toStdString();
    QVERIFY(errorOf([&] { co.check(); }).contains("already exists"));
  }

  void endToEndThroughTheFit() {
    // Subject → capture pair (no effects) → joint fit → maps near the truth.
    SubjectSpec spec;
    spec.width = spec.height = 64;
    Scene s = sceneWith({}, "capture-pair");
    s.subject = spec;
    s.renderMethod = "lut";
    const SimResult r = simulate(s, model());
    const Lut lut =
        buildLut(model(), makeLutCondition("led-sphere", s.rig, model().grid()), {{64, 10, 64, 4}});
    FitOptions o;
    o.pixels.whiteLevel = s.camera.whiteLevel;
    const FitResult fit =
        fitImages(model(), s.rig, lut, r.shots[0].image, &r.shots[1].image, nullptr, o);
    double cmError = 0;
    std::size_t count = 0;
    for (std::size_t p = 0; p < r.truth.pixelCount(); ++p) {
      if (r.truth.channel("mask")[p] < 0.5f || fit.maps.channel("mask")[p] < 0.5f) continue;
      cmError +=
          std::abs(fit.maps.channel("Cm")[p] - r.truth.channel("Cm")[p]) / r.truth.channel("Cm")[p];
      ++count;
    }
    QVERIFY(count > 2000);
    QVERIFY2(cmError / count < 0.1, qPrintable(QString::number(cmError / count)));
  }
};

QTEST_GUILESS_MAIN(TestSim)
#include "test_sim.moc"
