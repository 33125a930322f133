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

void requireRgb(const Image& image, const std::string& source) {
  if (image.channels < 3)
    fail(source, ": a chart photograph needs three colour channels, the image has ",
         image.channels);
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
  if (!(o.innerFraction > 0 && o.innerFraction <= 0.9))
    fail(source, ": the sampled fraction of a patch must be in (0, 0.9], got ", o.innerFraction);
  if (!(o.trimFraction >= 0 && o.trimFraction < 0.5))
    fail(source, ": the trimmed fraction must be in [0, 0.5), got ", o.trimFraction);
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
      const long x = std::lround(p.x - 0.5), y = std::lround(p.y - 0.5);
      if (x < 0 || y < 0 || x >= image.width || y >= image.height)
        fail(source, ": patch ", i + 1, " falls outside the ", image.width, "x", image.height,
             " image (at ", p.x, ", ", p.y, ")");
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

// How well patches 19..24 read as the neutral row, white to black: the sum of the (capped) log
// luminance drops between neighbours. A chart read upside down scores low.
double neutralRowScore(const ChartSample& s) {
  double score = 0;
  for (int i = 18; i < 23; ++i) {
    const double a = s.patches[static_cast<std::size_t>(i)].rgb.sum();
    const double b = s.patches[static_cast<std::size_t>(i + 1)].rgb.sum();
    score += std::clamp(std::log(std::max(a, 1e-9) / std::max(b, 1e-9)), -1.0, 1.0);
  }
  return score;
}

}  // namespace

std::array<double, 8> parseChartCorners(std::string_view text) {
  const std::vector<double> v = parseNumberList(text, ',', 8, "chart corners");
  std::array<double, 8> out{};
  std::copy(v.begin(), v.end(), out.begin());
  const cv::Mat h = cornersToHomography(out);
  if (h.empty() || !std::isfinite(cv::determinant(h)) || std::abs(cv::determinant(h)) < 1e-12)
    fail("chart corners '", text, "': the four points do not span a quadrilateral");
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
  // mcc works on 8-bit BGR: scale by a high percentile so dim (single-LED) shots are visible too,
  // and encode with a display gamma.
  std::vector<float> maxima(image.pixelCount());
  for (std::size_t p = 0; p < maxima.size(); ++p)
    maxima[p] = std::max({image.at(p, 0), image.at(p, 1), image.at(p, 2)});
  auto nth = maxima.begin() + static_cast<std::ptrdiff_t>(0.995 * (maxima.size() - 1));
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
  if (!detector->process(bgr, cv::mcc::MCC24, 1))
    fail(source,
         ": no ColorChecker Classic found (give its corners with --corners: the centres "
         "of patches 1, 6, 24 and 19)");
  std::vector<cv::Point2f> box = detector->getBestColorChecker()->getBox();
  if (box.size() != 4) fail(source, ": the chart detector returned no usable outline");
  // The box runs along the outer edges of the patch grid: 6 pitches of 2.75 units (a patch of
  // 2.5 and a gap of 0.25) plus a gap, so 16.75 × 11.25, with the long side first.
  // A photograph is never mirrored: wind the box clockwise on screen (y down), so that only the
  // chart's two upright readings remain.
  double area = 0;
  for (std::size_t k = 0; k < 4; ++k)
    area += box[k].x * box[(k + 1) % 4].y - box[(k + 1) % 4].x * box[k].y;
  if (area < 0) std::reverse(box.begin(), box.end());
  if (cv::norm(box[1] - box[0]) < cv::norm(box[2] - box[1]))
    std::rotate(box.begin(), box.begin() + 1, box.end());
  const std::vector<cv::Point2f> boxUnits = {{0, 0}, {16.75f, 0}, {16.75f, 11.25f}, {0, 11.25f}};
  std::vector<cv::Point2f> centres = {{1.5f, 1.5f}, {15.25f, 1.5f}, {15.25f, 9.75f}, {1.5f, 9.75f}};
  std::optional<ChartSample> best;
  double bestScore = -1e300;
  for (int turn = 0; turn < 2; ++turn) {
    if (turn == 1) std::rotate(box.begin(), box.begin() + 2, box.end());
    std::vector<cv::Point2f> img;
    cv::perspectiveTransform(centres, img, cv::getPerspectiveTransform(boxUnits, box));
    std::array<double, 8> corners{};
    for (std::size_t k = 0; k < 4; ++k) {
      corners[2 * k] = img[k].x;
      corners[2 * k + 1] = img[k].y;
    }
    ChartSample s;
    try {
      s = sampleWith(image, cornersToHomography(corners), options, source);
    } catch (const Error&) {
      continue;  // this reading puts a patch outside the image
    }
    const double score = neutralRowScore(s);
    if (score > bestScore) {
      bestScore = score;
      best = std::move(s);
    }
  }
  if (!best) fail(source, ": the detected chart does not fit inside the image");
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

std::vector<Vec3> readChartCsv(const std::filesystem::path& path) {
  const std::string text = readTextFile(path);
  std::istringstream in(text);
  std::string line;
  std::vector<Vec3> out(24, Vec3::Constant(std::nan("")));
  std::vector<bool> seen(24, false);
  int lineNo = 0;
  while (std::getline(in, line)) {
    ++lineNo;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || line[0] == '#' || std::isalpha(static_cast<unsigned char>(line[0])))
      continue;  // header or comment
    std::vector<double> v;
    std::size_t pos = 0;
    while (v.size() < 4 && pos <= line.size()) {
      const std::size_t comma = std::min(line.find(',', pos), line.size());
      v.push_back(parseNumber(std::string_view(line).substr(pos, comma - pos),
                              concat(path.string(), ":", lineNo)));
      pos = comma + 1;
    }
    if (v.size() < 4) fail(path.string(), ":", lineNo, ": expected index,r,g,b");
    const int index = static_cast<int>(v[0]);
    if (index != v[0] || index < 1 || index > 24)
      fail(path.string(), ":", lineNo, ": patch index must be 1..24, got ", v[0]);
    if (seen[static_cast<std::size_t>(index - 1)])
      fail(path.string(), ":", lineNo, ": patch ", index, " appears twice");
    seen[static_cast<std::size_t>(index - 1)] = true;
    out[static_cast<std::size_t>(index - 1)] = Vec3(v[1], v[2], v[3]);
  }
  for (int i = 0; i < 24; ++i)
    if (!seen[static_cast<std::size_t>(i)]) fail(path.string(), ": patch ", i + 1, " is missing");
  return out;
}

}  // namespace skin
