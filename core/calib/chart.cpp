#include "core/calib/chart.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <opencv2/mcc.hpp>
#include <set>
#include <sstream>

#include "core/spectral/table_io.h"
#include "core/util/error.h"
#include "core/util/parse.h"

namespace skin {
namespace {

// Patch centres in grid units: patch (column c, row r) sits at (c, r); the corners are patches 1,
// 6, 24 and 19.
const std::vector<cv::Point2f> kCornerGrid = {{0, 0}, {5, 0}, {5, 3}, {0, 3}};

// A reading of the chart that puts a patch outside the image (other failures are real errors).
struct OutsideImage : Error {
  using Error::Error;
};

void requireRgb(const Image& image, const std::string& source) {
  if (image.channels < 3)
    fail(source, ": a chart photograph needs three colour channels, the image has ",
         image.channels);
  if (image.pixelCount() == 0) fail(source, ": the image is empty");
}

void validate(const ChartOptions& o, const std::string& source) {
  try {
    o.check();
  } catch (const Error& e) {
    fail(source, ": ", e.what());
  }
}

double trimmedMean(std::vector<float>& v, double trim) {
  std::sort(v.begin(), v.end());
  const auto drop = static_cast<std::size_t>(std::floor(trim * static_cast<double>(v.size())));
  double sum = 0;
  std::size_t n = 0;
  for (std::size_t i = drop; i + drop < v.size(); ++i, ++n) sum += v[i];
  return n ? sum / static_cast<double>(n) : std::nan("");
}

ChartSample sampleWith(const Image& image, const cv::Mat& gridToImage, const ChartOptions& o,
                       const std::string& source) {
  validate(o, source);
  ChartSample out;
  std::vector<cv::Point2f> cornerPts;
  cv::perspectiveTransform(kCornerGrid, cornerPts, gridToImage);
  for (int k = 0; k < 4; ++k) {
    out.corners[static_cast<std::size_t>(2 * k)] = cornerPts[static_cast<std::size_t>(k)].x;
    out.corners[static_cast<std::size_t>(2 * k + 1)] = cornerPts[static_cast<std::size_t>(k)].y;
  }
  // The patch pitch in pixels (the shorter of the two directions) sets the sampling density.
  const double pitch = std::min(cv::norm(cornerPts[1] - cornerPts[0]) / 5.0,
                                cv::norm(cornerPts[3] - cornerPts[0]) / 3.0);
  if (!(pitch >= 2))
    fail(source, ": the chart's patches are ", pitch, " pixels apart; at least 2 are needed");
  const int steps = std::max(1, static_cast<int>(std::lround(o.innerFraction * pitch)));
  const double threshold = 0.999 * o.saturationLevel;
  for (int i = 0; i < 24; ++i) {
    std::vector<cv::Point2f> grid;
    for (int sy = 0; sy < steps; ++sy)
      for (int sx = 0; sx < steps; ++sx)
        grid.emplace_back(static_cast<float>(i % 6 + o.innerFraction * ((sx + 0.5) / steps - 0.5)),
                          static_cast<float>(i / 6 + o.innerFraction * ((sy + 0.5) / steps - 0.5)));
    std::vector<cv::Point2f> pts;
    cv::perspectiveTransform(grid, pts, gridToImage);
    std::set<std::size_t> pixels;
    for (const auto& p : pts) {
      // OpenCV's convention: pixel centres at integer coordinates.
      const long x = std::lround(p.x), y = std::lround(p.y);
      if (x < 0 || y < 0 || x >= image.width || y >= image.height)
        throw OutsideImage(concat(source, ": patch ", i + 1, " falls outside the ", image.width,
                                  "x", image.height, " image (at ", p.x, ", ", p.y, ")"));
      pixels.insert(static_cast<std::size_t>(y) * static_cast<std::size_t>(image.width) +
                    static_cast<std::size_t>(x));
    }
    ChartPatch patch;
    patch.index = i + 1;
    patch.pixels = pixels.size();
    for (int c = 0; c < 3; ++c) {
      std::vector<float> v;
      v.reserve(pixels.size());
      double sum = 0, sum2 = 0;
      for (std::size_t p : pixels) {
        const float x = image.at(p, c);
        if (!std::isfinite(x)) fail(source, ": patch ", i + 1, " holds a non-finite value");
        if (x >= threshold) patch.saturated = true;
        v.push_back(x);
        sum += x;
        sum2 += static_cast<double>(x) * x;
      }
      const double n = static_cast<double>(v.size());
      patch.rgb[c] = trimmedMean(v, o.trimFraction);
      patch.stddev[c] = std::sqrt(std::max(0.0, sum2 / n - (sum / n) * (sum / n)));
    }
    out.patches.push_back(patch);
  }
  return out;
}

cv::Mat cornersToHomography(const std::array<double, 8>& c) {
  std::vector<cv::Point2f> dst;
  for (int k = 0; k < 4; ++k)
    dst.emplace_back(static_cast<float>(c[static_cast<std::size_t>(2 * k)]),
                     static_cast<float>(c[static_cast<std::size_t>(2 * k + 1)]));
  return cv::getPerspectiveTransform(kCornerGrid, dst);
}

// How well patches 19..24 read as the neutral row, white to black, under any light and response:
// 10 per step that drops by more than 1 %, plus the sum of the (capped) log drops. The right
// reading scores 50 and more; a chart read upside down or mirrored has steps that rise.
double neutralRowScore(const ChartSample& s) {
  double score = 0;
  for (int i = 18; i < 23; ++i) {
    const double a = std::max(s.patches[static_cast<std::size_t>(i)].rgb.sum(), 1e-9);
    const double b = std::max(s.patches[static_cast<std::size_t>(i + 1)].rgb.sum(), 1e-9);
    score += (a > 1.01 * b ? 10 : 0) + std::clamp(std::log(a / b), -1.0, 1.0);
  }
  return score;
}

}  // namespace

void ChartOptions::check() const {
  if (!(innerFraction > 0 && innerFraction <= 0.9))
    fail("chart options: the sampled fraction of a patch (innerFraction) must be in (0, 0.9], got ",
         innerFraction);
  if (!(trimFraction >= 0 && trimFraction < 0.5))
    fail("chart options: the trimmed fraction (trimFraction) must be in [0, 0.5), got ",
         trimFraction);
  if (!(saturationLevel > 0) || !std::isfinite(saturationLevel))
    fail("chart options: the saturation level (saturationLevel) must be finite and positive, got ",
         saturationLevel);
}

std::array<double, 8> parseChartCorners(std::string_view text) {
  const std::vector<double> v = parseNumberList(text, ',', 8, "chart corners");
  std::array<double, 8> out{};
  std::copy(v.begin(), v.end(), out.begin());
  // Patches 1, 6, 24, 19 go round the chart: the quadrilateral must be convex with one turning
  // direction (a row-by-row order such as 1, 6, 19, 24 crosses itself).
  int positive = 0, negative = 0;
  for (int k = 0; k < 4; ++k) {
    const auto at = [&](int i) {
      return std::pair<double, double>(out[static_cast<std::size_t>(2 * (i % 4))],
                                       out[static_cast<std::size_t>(2 * (i % 4) + 1)]);
    };
    const auto [ax, ay] = at(k);
    const auto [bx, by] = at(k + 1);
    const auto [cx, cy] = at(k + 2);
    const double cross = (bx - ax) * (cy - by) - (by - ay) * (cx - bx);
    positive += cross > 0;
    negative += cross < 0;
  }
  if (positive != 4 && negative != 4)
    fail("chart corners '", text,
         "': expected the centres of patches 1, 6, 24 and 19 in that order, going round the "
         "chart (the four points must form a convex quadrilateral)");
  return out;
}

ChartSample sampleChart(const Image& image, const std::array<double, 8>& corners,
                        const ChartOptions& options, const std::string& source) {
  requireRgb(image, source);
  ChartSample s = sampleWith(image, cornersToHomography(corners), options, source);
  s.method = "corners";
  return s;
}

ChartSample detectChart(const Image& image, const ChartOptions& options,
                        const std::string& source) {
  requireRgb(image, source);
  validate(options, source);
  // mcc works on 8-bit BGR: scale by a high percentile so dim (single-LED) shots are visible too,
  // and encode with a display gamma; a small chart in a dark frame may need a higher percentile.
  std::vector<float> maxima(image.pixelCount());
  for (std::size_t p = 0; p < maxima.size(); ++p)
    maxima[p] = std::max({image.at(p, 0), image.at(p, 1), image.at(p, 2)});
  std::vector<cv::Point2f> box;
  for (const double percentile : {0.995, 0.9999, 1.0}) {
    auto nth = maxima.begin() +
               static_cast<std::ptrdiff_t>(percentile * static_cast<double>(maxima.size() - 1));
    std::nth_element(maxima.begin(), nth, maxima.end());
    const double scale = *nth > 0 ? 1.0 / *nth : 1.0;
    cv::Mat bgr(image.height, image.width, CV_8UC3);
    for (int y = 0; y < image.height; ++y)
      for (int x = 0; x < image.width; ++x) {
        const std::size_t p = static_cast<std::size_t>(y) * static_cast<std::size_t>(image.width) +
                              static_cast<std::size_t>(x);
        auto& px = bgr.at<cv::Vec3b>(y, x);
        for (int c = 0; c < 3; ++c) {
          const double v = std::clamp(image.at(p, c) * scale, 0.0, 1.0);
          px[2 - c] = static_cast<unsigned char>(std::lround(255 * std::pow(v, 1 / 2.2)));
        }
      }
    auto detector = cv::mcc::CCheckerDetector::create();
    if (detector->process(bgr, cv::mcc::MCC24, 1)) {
      box = detector->getBestColorChecker()->getBox();
      if (box.size() == 4) break;
    }
  }
  if (box.size() != 4)
    fail(source,
         ": no ColorChecker Classic found (give its corners with --corners: the centres "
         "of patches 1, 6, 24 and 19)");
  // The box runs along the outer edges of the patch grid: 6 pitches of 2.75 units (a patch of
  // 2.5 and a gap of 0.25) plus a gap, so 16.75 × 11.25. Which corner is patch 1's, and which
  // way round the box goes, is not trusted (mcc's colour match can come out flipped, a chart
  // may be upside down or foreshortened): all eight readings are scored on the neutral row, and
  // the best must be clearly ahead.
  const std::vector<cv::Point2f> boxUnits = {{0, 0}, {16.75f, 0}, {16.75f, 11.25f}, {0, 11.25f}};
  const std::vector<cv::Point2f> centres = {
      {1.5f, 1.5f}, {15.25f, 1.5f}, {15.25f, 9.75f}, {1.5f, 9.75f}};
  std::optional<ChartSample> best;
  double bestScore = -1e300, runnerUp = -1e300;
  for (int winding = 0; winding < 2; ++winding)
    for (int start = 0; start < 4; ++start) {
      std::vector<cv::Point2f> b = box;
      if (winding == 1) std::reverse(b.begin(), b.end());
      std::rotate(b.begin(), b.begin() + start, b.end());
      std::vector<cv::Point2f> img;
      cv::perspectiveTransform(centres, img, cv::getPerspectiveTransform(boxUnits, b));
      std::array<double, 8> corners{};
      for (std::size_t k = 0; k < 4; ++k) {
        corners[2 * k] = img[k].x;
        corners[2 * k + 1] = img[k].y;
      }
      ChartSample s;
      try {
        s = sampleWith(image, cornersToHomography(corners), options, source);
      } catch (const OutsideImage&) {
        continue;  // this reading puts a patch outside the image
      }
      const double score = neutralRowScore(s);
      if (score > bestScore) {
        runnerUp = bestScore;
        bestScore = score;
        best = std::move(s);
      } else {
        runnerUp = std::max(runnerUp, score);
      }
    }
  if (!best) fail(source, ": the detected chart does not fit inside the image");
  if (bestScore < 50 || (runnerUp >= 50 && bestScore - runnerUp < 0.5))
    fail(source, ": found a chart but cannot tell its orientation (neutral-row scores ", bestScore,
         " and ", runnerUp, "); give its corners with --corners");
  best->method = "mcc";
  return *best;
}

std::vector<Vec3> ChartSample::rgb() const {
  std::vector<Vec3> out;
  for (const auto& p : patches) out.push_back(p.rgb);
  return out;
}

std::size_t ChartSample::saturatedCount() const {
  return static_cast<std::size_t>(std::count_if(patches.begin(), patches.end(),
                                                [](const ChartPatch& p) { return p.saturated; }));
}

nlohmann::json ChartSample::toJson() const {
  nlohmann::json ps = nlohmann::json::array();
  for (const auto& p : patches)
    ps.push_back({{"index", p.index},
                  {"rgb", {p.rgb[0], p.rgb[1], p.rgb[2]}},
                  {"stddev", {p.stddev[0], p.stddev[1], p.stddev[2]}},
                  {"pixels", p.pixels},
                  {"saturated", p.saturated}});
  return {{"patches", ps},
          {"corners", corners},
          {"method", method},
          {"saturated_patches", saturatedCount()}};
}

std::string ChartSample::toCsv() const {
  std::ostringstream o;
  o.precision(9);
  o << "index,r,g,b,sd_r,sd_g,sd_b,pixels,saturated\n";
  for (const auto& p : patches)
    o << p.index << ',' << p.rgb[0] << ',' << p.rgb[1] << ',' << p.rgb[2] << ',' << p.stddev[0]
      << ',' << p.stddev[1] << ',' << p.stddev[2] << ',' << p.pixels << ',' << (p.saturated ? 1 : 0)
      << '\n';
  return o.str();
}

ChartSample readChartCsv(const std::filesystem::path& path) {
  const std::string text = readTextFile(path);
  std::istringstream in(text);
  std::string line;
  ChartSample out;
  out.method = "csv";
  out.patches.resize(24);
  std::vector<bool> seen(24, false);
  int lineNo = 0;
  while (std::getline(in, line)) {
    ++lineNo;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || line[0] == '#' || std::isalpha(static_cast<unsigned char>(line[0])))
      continue;  // header or comment
    std::vector<std::string_view> fields;
    for (std::size_t pos = 0; pos <= line.size();) {
      const std::size_t comma = std::min(line.find(',', pos), line.size());
      fields.push_back(std::string_view(line).substr(pos, comma - pos));
      pos = comma + 1;
    }
    if (fields.size() < 4) fail(path.string(), ":", lineNo, ": expected index,r,g,b");
    const std::string where = concat(path.string(), ":", lineNo);
    const double index = parseNumber(fields[0], where);
    if (!(index >= 1 && index <= 24 && index == std::floor(index)))
      fail(where, ": patch index must be 1..24, got ", fields[0]);
    const auto i = static_cast<std::size_t>(index) - 1;
    if (seen[i]) fail(where, ": patch ", index, " appears twice");
    seen[i] = true;
    ChartPatch& p = out.patches[i];
    p.index = static_cast<int>(index);
    for (int c = 0; c < 3; ++c)
      p.rgb[c] = parseNumber(fields[static_cast<std::size_t>(1 + c)], where);
    if (fields.size() >= 9) p.saturated = parseNumber(fields[8], where) != 0;  // toCsv's layout
  }
  for (int i = 0; i < 24; ++i)
    if (!seen[static_cast<std::size_t>(i)]) fail(path.string(), ": patch ", i + 1, " is missing");
  return out;
}

}  // namespace skin
