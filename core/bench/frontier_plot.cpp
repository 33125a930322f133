#include "core/bench/frontier_plot.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "core/util/error.h"

namespace skin::bench {
namespace {

struct Point {
  std::string label;
  double seconds = 0, deltaE = 0;
  bool pareto = false;
};

std::map<std::string, std::vector<Point>> frontierSeries(const nlohmann::json& bench) {
  if (!bench.is_object() || !bench.contains("cases") || !bench["cases"].is_array())
    fail("bench results: no `cases` array (the output of skinstudio bench --json)");
  std::map<std::string, std::vector<Point>> series;
  for (const auto& c : bench["cases"]) {
    if (!c.is_object() || c.value("name", "") != "fit.frontier") continue;
    try {
      Point p;
      p.label = c.at("params").at("setting").get<std::string>();
      p.seconds = c.at("seconds").get<double>();
      p.deltaE = c.at("accuracy").at("reconstruction_w27_delta_e00").at("median").get<double>();
      p.pareto = c.at("extra").value("pareto", false);
      if (!(p.seconds > 0) || !std::isfinite(p.deltaE) || p.deltaE < 0)
        fail("setting '", p.label, "' has seconds ", p.seconds, " and dE00 ", p.deltaE);
      series[c.at("params").at("input_noise").get<std::string>()].push_back(p);
    } catch (const nlohmann::json::exception& e) {
      fail("bench results: a fit.frontier result without its fields (", e.what(), ")");
    }
  }
  if (series.empty())
    fail("bench results: no fit.frontier result (run bench --filter fit.frontier)");
  return series;
}

// One panel: log10 axes over the data's decades, grid lines at the decades, the points.
void drawPanel(cv::Mat& img, const cv::Rect& box, const std::string& title,
               const std::vector<Point>& points) {
  const cv::Scalar ink(40, 40, 40), grid(215, 215, 215), dot(70, 110, 200), best(200, 70, 40);
  double tMin = 1e300, tMax = 0, eMin = 1e300, eMax = 0;
  for (const Point& p : points) {
    tMin = std::min(tMin, p.seconds);
    tMax = std::max(tMax, p.seconds);
    eMin = std::min(eMin, std::max(p.deltaE, 1e-3));
    eMax = std::max(eMax, std::max(p.deltaE, 1e-3));
  }
  const double t0 = std::floor(std::log10(tMin)), t1 = std::ceil(std::log10(tMax) + 1e-9);
  const double e0 = std::floor(std::log10(eMin)), e1 = std::ceil(std::log10(eMax) + 1e-9);
  const int left = box.x + 70, right = box.x + box.width - 20, top = box.y + 40,
            bottom = box.y + box.height - 50;
  auto x = [&](double t) {
    return left + static_cast<int>((std::log10(t) - t0) / std::max(1.0, t1 - t0) * (right - left));
  };
  auto y = [&](double e) {
    return bottom - static_cast<int>((std::log10(std::max(e, 1e-3)) - e0) / std::max(1.0, e1 - e0) *
                                     (bottom - top));
  };
  const int font = cv::FONT_HERSHEY_SIMPLEX;
  for (double d = t0; d <= t1; ++d) {
    cv::line(img, {x(std::pow(10, d)), top}, {x(std::pow(10, d)), bottom}, grid, 1);
    cv::putText(img, (std::ostringstream() << std::pow(10, d) << " s").str(),
                {x(std::pow(10, d)) - 18, bottom + 22}, font, 0.45, ink, 1, cv::LINE_AA);
  }
  for (double d = e0; d <= e1; ++d) {
    cv::line(img, {left, y(std::pow(10, d))}, {right, y(std::pow(10, d))}, grid, 1);
    cv::putText(img, (std::ostringstream() << std::pow(10, d)).str(),
                {box.x + 8, y(std::pow(10, d)) + 5}, font, 0.45, ink, 1, cv::LINE_AA);
  }
  cv::rectangle(img, {left, top}, {right, bottom}, ink, 1);
  cv::putText(img, title, {left, box.y + 25}, font, 0.6, ink, 1, cv::LINE_AA);
  cv::putText(img, "fit time (median, log)", {(left + right) / 2 - 80, bottom + 42}, font, 0.45,
              ink, 1, cv::LINE_AA);
  for (const Point& p : points) {
    const cv::Point c(x(p.seconds), y(p.deltaE));
    cv::circle(img, c, 5, p.pareto ? best : dot, p.pareto ? cv::FILLED : 2, cv::LINE_AA);
    if (p.pareto) cv::putText(img, p.label, {c.x + 8, c.y - 6}, font, 0.42, best, 1, cv::LINE_AA);
  }
}

}  // namespace

Image plotFrontier(const nlohmann::json& bench, int width, int height) {
  const auto series = frontierSeries(bench);
  cv::Mat img(height, width, CV_8UC3, cv::Scalar(255, 255, 255));
  const int panels = static_cast<int>(series.size());
  int i = 0;
  for (const auto& [noise, points] : series) {
    const cv::Rect box(i * width / panels, 30, width / panels, height - 30);
    drawPanel(img, box, "noise: " + noise + "  -  W27 dE00 median (log); filled: Pareto-optimal",
              points);
    ++i;
  }
  std::string machine = "fit.frontier";
  if (bench.contains("machine") && bench["machine"].is_object())
    machine += "  |  lab_ns_per_call " +
               std::to_string(bench["machine"].value("lab_ns_per_call", 0.0)).substr(0, 5) +
               ", threads " + std::to_string(bench["machine"].value("threads", 0));
  cv::putText(img, machine, {10, 20}, cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(90, 90, 90), 1,
              cv::LINE_AA);
  Image out;
  out.width = width;
  out.height = height;
  out.channels = 3;
  out.pixels.resize(static_cast<std::size_t>(width * height * 3));
  for (int yy = 0; yy < height; ++yy)
    for (int xx = 0; xx < width; ++xx) {
      const cv::Vec3b& v = img.at<cv::Vec3b>(yy, xx);  // OpenCV's BGR
      for (int c = 0; c < 3; ++c)
        out.pixels[static_cast<std::size_t>((yy * width + xx) * 3 + c)] =
            static_cast<float>(v[2 - c]) / 255.0f;
    }
  return out;
}

}  // namespace skin::bench
