// Generated subjects (issue 26, "subjects in linear time"): each feature is applied over its own
// footprint only, and the maps stay those of applying every feature everywhere (checked against a
// brute-force evaluation here); the same bytes for a seed on any thread count; features at the
// edge clipped, not wrapped; tiny sizes and huge feature counts.
#include <QTest>
#include <cmath>
#include <cstring>
#include <random>

#include "core/sim/subject.h"
#include "core/skin/model_config.h"
#include "tests/test_support.h"

using namespace skin;
using skin::test::errorOf;
using skin::test::near;

namespace {

using Features = std::vector<SubjectFeature>;

bool sameBytes(const MapBundle& a, const MapBundle& b) {
  if (a.width != b.width || a.height != b.height || a.channels.size() != b.channels.size())
    return false;
  for (const auto& [name, values] : a.channels) {
    const auto it = b.channels.find(name);
    if (it == b.channels.end() || it->second.size() != values.size() ||
        std::memcmp(values.data(), it->second.data(), values.size() * sizeof(float)) != 0)
      return false;
  }
  return true;
}

// The same bytes in every channel at pixel p (but the normals when `normals` is false: they
// follow the neighbours' heights).
bool samePixel(const MapBundle& a, const MapBundle& b, std::size_t p, bool normals = true) {
  for (const auto& [name, values] : a.channels)
    if ((normals || name.rfind("normal_", 0) != 0) &&
        std::memcmp(&values[p], &b.channel(name)[p], sizeof(float)) != 0)
      return false;
  return true;
}

SubjectSpec spec(const char* kind, int w, int h, std::uint64_t seed = 1) {
  SubjectSpec s;
  s.kind = kind;
  s.width = w;
  s.height = h;
  s.seed = seed;
  return s;
}

MapBundle bare(const SubjectSpec& s) {
  return makeSubject(s, Features{});
}

// A pixel of the subject with every feature applied at full support (no footprint) to the bare
// skin's pixel, in the features' order: the picture the footprints must keep.
struct Truth {
  double cm, betam, ch, che, height;
};
Truth bruteForce(const MapBundle& base, const Features& features, int x, int y) {
  const std::size_t p = static_cast<std::size_t>(y) * static_cast<std::size_t>(base.width) +
                        static_cast<std::size_t>(x);
  Truth t{base.channel("Cm")[p], base.channel("betam")[p], base.channel("Ch")[p],
          base.channel("Che")[p], base.channel("height")[p]};
  for (const SubjectFeature& f : features) {
    const double g =
        std::exp(-((x - f.x) * (x - f.x) + (y - f.y) * (y - f.y)) / (2 * f.sigma * f.sigma));
    switch (f.kind) {
      case FeatureKind::Spot:
        t.cm *= 1 + (f.strength - 1) * g;
        break;
      case FeatureKind::Mole:
        t.cm *= 1 + (f.strength - 1) * g;
        t.betam += (0.97 - t.betam) * g;
        break;
      case FeatureKind::Pore:
        t.cm *= 1 + f.strength * g;
        t.height -= 0.05 * g;
        break;
      case FeatureKind::Blemish:
        t.ch += f.strength * g;
        t.che += (0.5 - t.che) * g;
        break;
    }
  }
  return t;
}

// Off the model's range bounds: there the map holds the clamped value, not the product.
bool inside(double v, const ParameterRange& r) {
  return v > r.min * (1 + 1e-5) && v < r.max * (1 - 1e-5);
}

// `subject` (made with `features`) against the brute force at pixel (x, y) of the skin, to a
// relative `tol`: a float's rounding and the tails cut at each footprint (2^-24 each).
void checkPixel(const MapBundle& subject, const MapBundle& base, const Features& features, int x,
                int y, double tol = 1e-6) {
  static const SkinModelConfig config;
  const std::size_t p = static_cast<std::size_t>(y) * static_cast<std::size_t>(subject.width) +
                        static_cast<std::size_t>(x);
  if (base.channel("mask")[p] < 0.5f) {  // the background: no features there
    QVERIFY2(samePixel(subject, base, p, false),
             qPrintable(QString("background %1,%2").arg(x).arg(y)));
    return;
  }
  const Truth t = bruteForce(base, features, x, y);
  const QByteArray at = "(" + QByteArray::number(x) + ", " + QByteArray::number(y) + ")";
  const struct {
    const char* name;
    double truth, base;
    const ParameterRange& range;
  } channels[] = {{"Cm", t.cm, base.channel("Cm")[p], config.cm},
                  {"betam", t.betam, base.channel("betam")[p], config.betam},
                  {"Ch", t.ch, base.channel("Ch")[p], config.ch},
                  {"Che", t.che, base.channel("Che")[p], config.che}};
  for (const auto& c : channels)
    if (inside(c.truth, c.range) && inside(c.base, c.range))
      CHECKED(near(subject.channel(c.name)[p], c.truth, tol * std::abs(c.truth) + 1e-12,
                   (QByteArray(c.name) + " at " + at).constData()));
  CHECKED(near(subject.channel("height")[p], t.height, tol * std::abs(t.height) + 1e-9,
               ("height at " + at).constData()));
}

void checkAllPixels(const MapBundle& subject, const MapBundle& base, const Features& features) {
  for (int y = 0; y < subject.height; ++y)
    for (int x = 0; x < subject.width; ++x) CHECKED(checkPixel(subject, base, features, x, y));
}

// Pixels beyond every feature's reach (and their neighbours, which set their normals) are the bare
// skin's, byte for byte; `outside` counts them.
void checkOutsideIsBare(const MapBundle& subject, const MapBundle& base, const Features& features,
                        int& outside) {
  outside = 0;
  for (int y = 0; y < subject.height; ++y)
    for (int x = 0; x < subject.width; ++x) {
      bool covered = false;
      for (const SubjectFeature& f : features)
        covered = covered || std::hypot(x - f.x, y - f.y) <= featureReach(f) + 1.5;
      if (covered) continue;
      ++outside;
      const std::size_t p = static_cast<std::size_t>(y * subject.width + x);
      if (!samePixel(subject, base, p)) {
        QVERIFY2(false, qPrintable(QString("pixel %1,%2 is outside every feature's footprint "
                                           "but differs from the bare skin")
                                       .arg(x)
                                       .arg(y)));
        return;
      }
    }
}

}  // namespace

class TestSubject : public QObject {
  Q_OBJECT

 private slots:
  void sameSeedSameBytes() {
    for (const char* kind : {"face", "patch"}) {
      const SubjectSpec s = spec(kind, 120, 90, 7);
      const MapBundle a = makeSubject(s), b = makeSubject(s);
      QVERIFY(sameBytes(a, b));
      QVERIFY(a.channel("Cm") != makeSubject(spec(kind, 120, 90, 8)).channel("Cm"));
      QVERIFY(subjectFeatures(s).size() == (std::string(kind) == "face" ? 1594u : 16u));
    }
  }

  void threadCountDoesNotChangeBytes() {
    // Odd sizes (not a whole number of tiles) and a grain of rows that differs per thread count.
    for (const char* kind : {"face", "patch"}) {
      SubjectSpec s = spec(kind, 211, 157, 3);
      s.vein = s.tattoo = std::string(kind) == "patch";
      JobContext one, two, five;
      one.threads = 1;
      two.threads = 2;
      five.threads = 5;
      const MapBundle a = makeSubject(s, one);
      QVERIFY(sameBytes(a, makeSubject(s, two)));
      QVERIFY(sameBytes(a, makeSubject(s, five)));
    }
  }

  void mapsAreTheBruteForceSum() {
    // Every pixel against all features at full support: a missed tile, a footprint cut too
    // short or a feature applied twice shows here.
    for (const char* kind : {"face", "patch"}) {
      const SubjectSpec s = spec(kind, 128, 112, 5);
      const Features features = subjectFeatures(s);
      const MapBundle subject = makeSubject(s), base = bare(s);
      CHECKED(checkAllPixels(subject, base, features));
      const std::size_t p = 56 * 128 + 64;  // the features do change the skin
      QVERIFY(subject.channel("Cm") != base.channel("Cm"));
      QCOMPARE(subject.channel("mask")[p], 1.0f);
    }
  }

  void theFootprintIsWhereTheFeatureFadesOut() {
    // The reach: the largest change a feature makes there is 2^-24 of the channel.
    const SubjectFeature spot{FeatureKind::Spot, 0, 0, 3.0, 2.5};
    const double r = featureReach(spot);
    near(1.5 * std::exp(-r * r / (2 * 9.0)), 0x1p-24, 1e-15, "Spot at its reach");
    const SubjectFeature mole{FeatureKind::Mole, 0, 0, 2.0, 1.5};  // betam's pull dominates
    const double rm = featureReach(mole);
    near(std::exp(-rm * rm / 8.0), 0x1p-24, 1e-15, "Mole at its reach");
    QCOMPARE(featureReach({FeatureKind::Spot, 0, 0, 3.0, 1.0}), 0.0);  // changes nothing
    QVERIFY(featureReach({FeatureKind::Pore, 0, 0, 3.0, 0.2}) < r);

    // A few features on a face: outside their footprints the face is the bare one, exactly.
    const SubjectSpec s = spec("face", 96, 96);
    const Features features = {{FeatureKind::Spot, 40, 50, 2.0, 2.0},
                               {FeatureKind::Mole, 60, 30, 1.5, 5.0},
                               {FeatureKind::Pore, 48, 70, 1.0, 0.2},
                               {FeatureKind::Spot, 20, 20, 2.0, 1.0}};  // reach 0: no footprint
    const MapBundle subject = makeSubject(s, features), base = bare(s);
    int outside = 0;
    CHECKED(checkOutsideIsBare(subject, base, features, outside));
    QVERIFY(outside > 96 * 96 - 1200);
    CHECKED(checkAllPixels(subject, base, features));
    QVERIFY(subject.channel("Cm")[50 * 96 + 40] > 1.9f * base.channel("Cm")[50 * 96 + 40]);
    // The seed's own features too.
    const SubjectSpec seeded = spec("patch", 100, 100, 2);
    CHECKED(
        checkOutsideIsBare(makeSubject(seeded), bare(seeded), subjectFeatures(seeded), outside));
    QVERIFY(outside > 100);
  }

  void featuresAtTheEdgeAreClippedNotWrapped() {
    // A patch is skin to its borders. Right and bottom edge features, one centred off the
    // image to the left: the opposite borders stay bare, the feature off the image still
    // darkens the pixels it reaches, one far outside changes nothing.
    const SubjectSpec s = spec("patch", 100, 70);
    const Features features = {{FeatureKind::Spot, 99.4, 35, 4.0, 3.0},
                               {FeatureKind::Blemish, 50, 69.8, 5.0, 0.05},
                               {FeatureKind::Spot, -6, 10, 4.0, 3.0},
                               {FeatureKind::Mole, -500, 500, 10.0, 8.0}};
    const MapBundle subject = makeSubject(s, features), base = bare(s);
    int outside = 0;
    CHECKED(checkOutsideIsBare(subject, base, features, outside));
    QVERIFY(outside > 100 * 70 / 2);
    CHECKED(checkAllPixels(subject, base, features));
    const auto at = [&](int x, int y) { return static_cast<std::size_t>(y * 100 + x); };
    QVERIFY(samePixel(subject, base, at(0, 35)));   // across from the right-edge spot
    QVERIFY(samePixel(subject, base, at(50, 0)));   // across from the bottom-edge blemish
    QVERIFY(samePixel(subject, base, at(99, 10)));  // across from the spot off the left edge
    QVERIFY(subject.channel("Cm")[at(99, 35)] > 1.5f * base.channel("Cm")[at(99, 35)]);
    QVERIFY(subject.channel("Ch")[at(50, 69)] > base.channel("Ch")[at(50, 69)] + 0.03f);
    QVERIFY(subject.channel("Cm")[at(0, 10)] > 1.05f * base.channel("Cm")[at(0, 10)]);
  }

  void tinySizesAndHugeFeatureCounts() {
    for (const char* kind : {"face", "patch"}) {
      const SubjectSpec tiny = spec(kind, 8, 8);
      const MapBundle m = makeSubject(tiny);  // ~1600 features on 64 pixels
      QVERIFY(m.pixelCount() == 64);
      for (float v : m.channel("Cm")) QVERIFY(std::isfinite(v));
      CHECKED(checkAllPixels(m, bare(tiny), subjectFeatures(tiny)));
    }
    // 200 000 pores and a few spots on a 256² face; a feature far larger than the image.
    const SubjectSpec s = spec("face", 256, 256);
    std::mt19937_64 rng(11);
    std::uniform_real_distribution<double> pos(-20, 276), sigma(0.3, 2.0);
    Features many;
    for (int i = 0; i < 200000; ++i)
      many.push_back({i % 50 ? FeatureKind::Pore : FeatureKind::Spot, pos(rng), pos(rng),
                      sigma(rng), i % 50 ? 0.05 : 1.3});
    many.push_back({FeatureKind::Spot, 128, 128, 1e7, 1.2});
    const MapBundle crowded = makeSubject(s, many), base = bare(s);
    // ~2.3 features a pixel: their cut tails add up to a few 1e-6 of Cm.
    for (int k = 0; k < 16; ++k)
      CHECKED(checkPixel(crowded, base, many, 40 + 11 * k, 30 + 13 * k, 2e-5));
    for (float v : crowded.channel("height")) QVERIFY(std::isfinite(v));
  }

  void errorsAndCancelling() {
    const SubjectSpec s = spec("patch", 32, 32);
    QVERIFY(errorOf([&] {
              makeSubject(s, Features{{FeatureKind::Spot, 1, 1, 0.0, 2}});
            }).contains("feature 0"));
    QVERIFY(errorOf([&] {
              makeSubject(s, Features{{}, {FeatureKind::Spot, std::nan(""), 1, 1, 2}});
            }).contains("feature 1"));
    QVERIFY(errorOf([] { subjectFeatures(spec("maps:x.exr", 32, 32)); }).contains("maps:x.exr"));
    QVERIFY(errorOf([] { subjectFeatures(spec("face", 4, 32)); }).contains("4x32"));
    CancelToken token;
    token.cancel();
    JobContext ctx;
    ctx.cancel = &token;
    QVERIFY_THROWS_EXCEPTION(Cancelled, makeSubject(s, ctx));
  }
};

QTEST_GUILESS_MAIN(TestSubject)
#include "test_subject.moc"
