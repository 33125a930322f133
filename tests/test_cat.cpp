// Tests for core/color/cat: von Kries chromatic adaptation with the published cone matrices (as
// tabulated in colour-science's colour/adaptation/datasets/cat.py) and the white-maps-to-white
// property.
#include <QByteArray>
#include <QObject>
#include <QString>
#include <QTest>

#include <Eigen/LU>
#include <array>
#include <cmath>
#include <limits>
#include <set>
#include <string_view>
#include <utility>

#include "core/color/cat.h"
#include "core/color/conversions.h"
#include "core/util/error.h"
#include "tests/test_support.h"

namespace {

using namespace skin::test;
using skin::CatMethod;
using skin::Mat3;
using skin::Vec3;

QByteArray nameOf(CatMethod m) {
  const std::string_view n = skin::catName(m);
  return QByteArray(n.data(), static_cast<qsizetype>(n.size()));
}

void nearMat(const Mat3& actual, const Mat3& expected, double tol, const char* what) {
  nearAll(actual, expected, tol, what);
}

Mat3 rows(const std::array<double, 9>& v) {
  Mat3 m;
  m << v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8];
  return m;
}

// ORACLES O1 (colour-science colour/adaptation/datasets/cat.py), row-major.
struct Published {
  CatMethod method;
  const char* name;
  std::array<double, 9> m;
};

// clang-format off
const std::array<Published, 10> kPublished = {{
    {CatMethod::XyzScaling, "xyz-scaling",
     {1.0, 0.0, 0.0,
      0.0, 1.0, 0.0,
      0.0, 0.0, 1.0}},
    {CatMethod::VonKries, "von-kries",
     { 0.4002400,  0.7076000, -0.0808100,
      -0.2263000,  1.1653200,  0.0457000,
       0.0000000,  0.0000000,  0.9182200}},
    {CatMethod::Bradford, "bradford",
     { 0.8951000,  0.2664000, -0.1614000,
      -0.7502000,  1.7135000,  0.0367000,
       0.0389000, -0.0685000,  1.0296000}},
    {CatMethod::Sharp, "sharp",
     { 1.2694, -0.0988, -0.1706,
      -0.8364,  1.8006,  0.0357,
       0.0297, -0.0315,  1.0018}},
    {CatMethod::Fairchild, "fairchild",
     { 0.8562,  0.3372, -0.1934,
      -0.8360,  1.8327,  0.0033,
       0.0357, -0.0469,  1.0112}},
    {CatMethod::Cmccat2000, "cmccat2000",
     { 0.7982,  0.3389, -0.1371,
      -0.5918,  1.5512,  0.0406,
       0.0008,  0.0239,  0.9753}},
    {CatMethod::Cat02, "cat02",
     { 0.7328,  0.4296, -0.1624,
      -0.7036,  1.6975,  0.0061,
       0.0030,  0.0136,  0.9834}},
    {CatMethod::Cat16, "cat16",
     { 0.401288,  0.650173, -0.051461,
      -0.250268,  1.204414,  0.045854,
      -0.002079,  0.048952,  0.953127}},
    {CatMethod::Bianco2010, "bianco-2010",
     { 0.8752,  0.2787, -0.1539,
      -0.8904,  1.8709,  0.0195,
      -0.0061,  0.0162,  0.9899}},
    {CatMethod::BiancoPc2010, "bianco-pc-2010",
     { 0.6489,  0.3915, -0.0404,
      -0.3775,  1.3055,  0.0720,
      -0.0271,  0.0888,  0.9383}},
}};
// clang-format on

struct NamedWhite {
  const char* name;
  Vec3 xyz;
};

const std::array<NamedWhite, 5> kWhites = {{
    {"D65", Vec3(0.95047, 1.0, 1.08883)},
    {"D50", Vec3(0.9642956764, 1.0, 0.8251046025)},
    {"A", Vec3(1.0984660695, 1.0, 0.3558228003)},
    {"greenish", Vec3(0.9, 1.0, 0.7)},
    {"bluish", Vec3(1.1, 1.0, 1.6)},
}};

const std::array<Vec3, 5> kSamples = {
    Vec3(0.20654008, 0.12197225, 0.05136952), Vec3(0.14222010, 0.23042768, 0.10495772),
    Vec3(0.07818780, 0.06157201, 0.28099326), Vec3(95.047, 100.0, 108.883), Vec3(-0.01, 0.02, 0.5)};

CatMethod methodAt(int index) {
  return skin::allCatMethods()[static_cast<std::size_t>(index)];
}
const NamedWhite& whiteAt(int index) {
  return kWhites[static_cast<std::size_t>(index)];
}

void addMethodRows() {
  QTest::addColumn<int>("method");
  for (int i = 0; i < static_cast<int>(skin::allCatMethods().size()); ++i)
    QTest::newRow(nameOf(methodAt(i)).constData()) << i;
}

}  // namespace

class TestCat : public QObject {
  Q_OBJECT

 private slots:
  void allMethodsListed();
  void coneMatrices_data();
  void coneMatrices();
  void namesRoundTrip_data();
  void namesRoundTrip();
  void unknownNameThrows_data();
  void unknownNameThrows();
  void adaptationProperties_data();
  void adaptationProperties();
  void sameWhiteIsIdentity_data();
  void sameWhiteIsIdentity();
  void bradfordLindbloom();
  void vonKriesSanity();
  void nonFiniteThrows_data();
  void nonFiniteThrows();
  void nonPositiveConeResponseThrows_data();
  void nonPositiveConeResponseThrows();
  void zeroXyzAdaptsToZero();
  void extremeWhitesAndOverflow_data();
  void extremeWhitesAndOverflow();
};

void TestCat::allMethodsListed() {
  const auto all = skin::allCatMethods();
  QCOMPARE(static_cast<int>(all.size()), 10);
  std::set<int> seen;
  for (std::size_t i = 0; i < all.size(); ++i) {
    QVERIFY2(all[i] == kPublished[i].method, kPublished[i].name);
    seen.insert(static_cast<int>(all[i]));
  }
  QCOMPARE(static_cast<int>(seen.size()), 10);
  QVERIFY(skin::kDefaultCat == CatMethod::Bianco2010);
  QCOMPARE(nameOf(skin::kDefaultCat), QByteArray("bianco-2010"));
}

void TestCat::coneMatrices_data() {
  QTest::addColumn<int>("index");
  for (int i = 0; i < static_cast<int>(kPublished.size()); ++i)
    QTest::newRow(kPublished[static_cast<std::size_t>(i)].name) << i;
}

void TestCat::coneMatrices() {
  QFETCH(int, index);
  const Published& p = kPublished[static_cast<std::size_t>(index)];
  const Mat3& m = skin::catConeMatrix(p.method);
  CHECKED(nearMat(m, rows(p.m), 1e-12, p.name));
  if (p.method == CatMethod::XyzScaling) QVERIFY(m == Mat3::Identity());
  // Invertible (the adaptation takes M⁻¹ at run time) and the same object on every call.
  QVERIFY(std::abs(m.determinant()) > 0.1);
  QVERIFY(&skin::catConeMatrix(p.method) == &m);
}

void TestCat::namesRoundTrip_data() {
  QTest::addColumn<int>("index");
  for (int i = 0; i < static_cast<int>(kPublished.size()); ++i)
    QTest::newRow(kPublished[static_cast<std::size_t>(i)].name) << i;
}

void TestCat::namesRoundTrip() {
  QFETCH(int, index);
  const Published& p = kPublished[static_cast<std::size_t>(index)];
  QCOMPARE(nameOf(p.method), QByteArray(p.name));
  QVERIFY(skin::parseCatMethod(p.name) == p.method);
  QVERIFY(skin::parseCatMethod(skin::catName(p.method)) == p.method);
}

void TestCat::unknownNameThrows_data() {
  QTest::addColumn<QString>("name");
  for (const char* n :
       {"", "bradfordx", "cmccat97", "cat02-brill-2008", "bianco", "xyz", "vonkries"})
    QTest::newRow(*n ? n : "(empty)") << QString::fromUtf8(n);
}

void TestCat::unknownNameThrows() {
  QFETCH(QString, name);
  const QByteArray utf8 = name.toUtf8();
  const std::string_view view(utf8.constData(), static_cast<std::size_t>(utf8.size()));
  QVERIFY_THROWS_EXCEPTION(skin::Error, skin::parseCatMethod(view));
  try {
    skin::parseCatMethod(view);
    QFAIL("parseCatMethod accepted an unknown name");
  } catch (const skin::Error& e) {
    const QByteArray msg(e.what());
    QVERIFY2(msg.contains(utf8), e.what());
    for (const Published& p : kPublished) {
      const QByteArray what = "message lists '" + QByteArray(p.name) + "': " + msg;
      QVERIFY2(msg.contains(p.name), what.constData());
    }
  }
}

void TestCat::adaptationProperties_data() {
  QTest::addColumn<int>("method");
  QTest::addColumn<int>("source");
  QTest::addColumn<int>("destination");
  for (int m = 0; m < static_cast<int>(skin::allCatMethods().size()); ++m)
    for (int s = 0; s < static_cast<int>(kWhites.size()); ++s)
      for (int d = 0; d < static_cast<int>(kWhites.size()); ++d)
        if (s != d)
          QTest::addRow("%s %s->%s", nameOf(methodAt(m)).constData(), whiteAt(s).name,
                        whiteAt(d).name)
              << m << s << d;
}

void TestCat::adaptationProperties() {
  QFETCH(int, method);
  QFETCH(int, source);
  QFETCH(int, destination);
  const CatMethod m = methodAt(method);
  const Vec3& src = whiteAt(source).xyz;
  const Vec3& dst = whiteAt(destination).xyz;
  const Mat3 a = skin::adaptationMatrix(m, src, dst);
  QVERIFY2(a.allFinite(), str(a).constData());

  // The source white maps to the destination white.
  CHECKED(nearVecRel(a * src, dst, 1e-12, "A * source white"));
  // On every white scale (Y = 100 here).
  CHECKED(nearVecRel(skin::adaptationMatrix(m, 100.0 * src, 100.0 * dst) * (100.0 * src),
                     100.0 * dst, 1e-12, "A * source white on the Y = 100 scale"));

  // The reverse adaptation is the inverse.
  const Mat3 back = skin::adaptationMatrix(m, dst, src);
  CHECKED(nearMat(a * back, Mat3::Identity(), 1e-12, "A(src, dst) * A(dst, src)"));
  CHECKED(nearMat(back * a, Mat3::Identity(), 1e-12, "A(dst, src) * A(src, dst)"));

  // Von Kries structure: in the cone space A is diag(M·dst / M·src).
  const Mat3& cone = skin::catConeMatrix(m);
  const Vec3 gain = (cone * dst).cwiseQuotient(cone * src);
  const Mat3 diag = gain.asDiagonal();
  CHECKED(nearMat(cone * a * cone.inverse(), diag, 1e-12, "M A M⁻¹"));
  if (m == CatMethod::XyzScaling)
    CHECKED(nearMat(a, dst.cwiseQuotient(src).asDiagonal().toDenseMatrix(), 1e-15,
                    "XYZ scaling is diag(dst / src)"));

  // adapt() is the matrix applied to the colour.
  for (const Vec3& xyz : kSamples) {
    const Vec3 adapted = skin::adapt(m, xyz, src, dst);
    const QByteArray what = "adapt" + str(xyz);
    CHECKED(nearVecRel(adapted, a * xyz, 1e-15, what.constData()));
    CHECKED(nearVecRel(skin::adapt(m, adapted, dst, src), xyz, 1e-12, "adapt there and back"));
  }
  CHECKED(nearVecRel(skin::adapt(m, src, src, dst), dst, 1e-12, "adapt(source white)"));
}

void TestCat::sameWhiteIsIdentity_data() {
  QTest::addColumn<int>("method");
  QTest::addColumn<int>("white");
  for (int m = 0; m < static_cast<int>(skin::allCatMethods().size()); ++m)
    for (int w = 0; w < static_cast<int>(kWhites.size()); ++w)
      QTest::addRow("%s %s", nameOf(methodAt(m)).constData(), whiteAt(w).name) << m << w;
}

void TestCat::sameWhiteIsIdentity() {
  QFETCH(int, method);
  QFETCH(int, white);
  const CatMethod m = methodAt(method);
  const Vec3& w = whiteAt(white).xyz;
  CHECKED(nearMat(skin::adaptationMatrix(m, w, w), Mat3::Identity(), 1e-14, "A(w, w)"));
  for (const Vec3& xyz : kSamples)
    CHECKED(nearVecRel(skin::adapt(m, xyz, w, w), xyz, 1e-14, "adapt(xyz, w, w)"));
}

void TestCat::bradfordLindbloom() {
  // Lindbloom's published Bradford D65 -> D50 matrix for his whites.
  const Vec3 d65(0.95047, 1.0, 1.08883), d50(0.96422, 1.0, 0.82521);
  const Mat3 a = skin::adaptationMatrix(CatMethod::Bradford, d65, d50);
  const Mat3 lindbloom = rows({1.0478112, 0.0228866, -0.0501270, 0.0295424, 0.9904844, -0.0170491,
                               -0.0092345, 0.0150436, 0.7521316});
  CHECKED(nearMat(a, lindbloom, 2e-6, "Bradford D65 -> D50 (Lindbloom)"));
}

void TestCat::vonKriesSanity() {
  const Vec3 cone = skin::catConeMatrix(CatMethod::VonKries) * Vec3(0.95047, 1.0, 1.08883);
  for (int i = 0; i < 3; ++i) {
    const QByteArray what = "D65-normalised HPE cone response " + QByteArray::number(i + 1);
    CHECKED(near(cone[i], 1.0, 1e-3, what.constData()));
  }
}

void TestCat::nonFiniteThrows_data() {
  QTest::addColumn<int>("argument");  // 0 source white, 1 destination white, 2 XYZ
  QTest::addColumn<int>("component");
  QTest::addColumn<double>("value");
  const std::array<const char*, 3> args = {"source white", "destination white", "xyz"};
  const std::array<std::pair<double, const char*>, 3> bad = {
      {{kNaN, "nan"}, {kInf, "+inf"}, {-kInf, "-inf"}}};
  for (int a = 0; a < 3; ++a)
    for (int c = 0; c < 3; ++c)
      for (const auto& [value, label] : bad)
        QTest::addRow("%s[%d]=%s", args[static_cast<std::size_t>(a)], c, label) << a << c << value;
}

void TestCat::nonFiniteThrows() {
  QFETCH(int, argument);
  QFETCH(int, component);
  QFETCH(double, value);
  for (const CatMethod m : skin::allCatMethods()) {
    std::array<Vec3, 3> in = {kWhites[0].xyz, kWhites[2].xyz, kSamples[0]};
    QVERIFY_THROWS_NO_EXCEPTION(skin::adapt(m, in[2], in[0], in[1]));
    in[static_cast<std::size_t>(argument)][component] = value;
    QVERIFY_THROWS_EXCEPTION(skin::Error, skin::adapt(m, in[2], in[0], in[1]));
    if (argument < 2)
      QVERIFY_THROWS_EXCEPTION(skin::Error, skin::adaptationMatrix(m, in[0], in[1]));
  }
}

void TestCat::nonPositiveConeResponseThrows_data() {
  addMethodRows();
}

void TestCat::nonPositiveConeResponseThrows() {
  QFETCH(int, method);
  const CatMethod m = methodAt(method);
  const Mat3& cone = skin::catConeMatrix(m);
  const Vec3 good = kWhites[0].xyz;
  const Vec3 xyz = kSamples[0];

  const auto expectThrow = [&](const Vec3& white, const char* what) {
    const QByteArray tag = nameOf(m) + ": " + what + " " + str(white);
    QVERIFY_THROWS_EXCEPTION(skin::Error, skin::adaptationMatrix(m, white, good));
    QVERIFY_THROWS_EXCEPTION(skin::Error, skin::adaptationMatrix(m, good, white));
    QVERIFY_THROWS_EXCEPTION(skin::Error, skin::adapt(m, xyz, white, good));
    QVERIFY_THROWS_EXCEPTION(skin::Error, skin::adapt(m, xyz, good, white));
    try {
      skin::adaptationMatrix(m, white, good);
    } catch (const skin::Error& e) {
      QVERIFY2(QByteArray(e.what()).contains("white"), (tag + " -> " + e.what()).constData());
    }
  };

  CHECKED(expectThrow(Vec3::Zero(), "black"));
  CHECKED(expectThrow(-good, "negated D65"));
  // A white whose i-th cone response is slightly negative, the others positive.
  for (int i = 0; i < 3; ++i) {
    Vec3 response = Vec3::Ones();
    response[i] = -1e-3;
    const Vec3 white = cone.inverse() * response;
    QVERIFY(Vec3(cone * white)[i] < 0.0);
    CHECKED(expectThrow(white, "negative cone response"));
  }
  // (-1, 1, 1) is not a physical white: rejected for every method, even those (Von Kries,
  // CAT16) whose cone responses for it happen to be positive.
  CHECKED(expectThrow(Vec3(-1.0, 1.0, 1.0), "(-1, 1, 1)"));
}

void TestCat::zeroXyzAdaptsToZero() {
  for (const CatMethod m : skin::allCatMethods()) {
    for (std::size_t s = 0; s < kWhites.size(); ++s) {
      const Vec3 zero = skin::adapt(m, Vec3::Zero(), kWhites[s].xyz, kWhites[(s + 2) % 5].xyz);
      QVERIFY2(zero == Vec3::Zero(), (nameOf(m) + " " + str(zero)).constData());
    }
  }
}

void TestCat::extremeWhitesAndOverflow_data() {
  addMethodRows();
}

void TestCat::extremeWhitesAndOverflow() {
  // Issue 24 item 15: `color adapt` with a white of 1e-320 printed null matrices. Every gain and
  // matrix entry must be finite, or the call throws naming the white.
  QFETCH(int, method);
  const CatMethod m = methodAt(method);
  const Vec3 d65 = kWhites[0].xyz, illuminantA = kWhites[2].xyz;
  const Vec3 subnormal = d65 * 1e-320;
  for (const auto& whites : {std::pair{subnormal, d65}, std::pair{d65, subnormal}}) {
    // Not a structured binding: clang 14 (the asan preset) cannot capture one in a lambda.
    const QString message =
        errorOf([&] { skin::adaptationMatrix(m, whites.first, whites.second); });
    QVERIFY2(message.contains("white"), (nameOf(m) + ": '" + message.toUtf8() + "'").constData());
  }
  // Tiny but normal whites scale exactly: the matrix is the one of the unscaled whites.
  const Mat3 reference = skin::adaptationMatrix(m, illuminantA, d65);
  const Mat3 scaled = skin::adaptationMatrix(m, illuminantA * 1e-300, d65 * 1e-300);
  CHECKED(nearMat(scaled, reference, 1e-12, (nameOf(m) + " whites scaled by 1e-300").constData()));
  // Finite XYZ whose adapted value overflows: an error, not infinities.
  const Vec3 huge(1.5e308, 1.5e308, 1.5e308);
  const QString overflow = errorOf([&] { skin::adapt(m, huge, illuminantA, d65); });
  QVERIFY2(overflow.contains("adapted XYZ"),
           (nameOf(m) + ": '" + overflow.toUtf8() + "'").constData());
}

QTEST_APPLESS_MAIN(TestCat)
#include "test_cat.moc"
