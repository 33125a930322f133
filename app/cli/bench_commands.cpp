// skinstudio bench [--quick] [--json] [--filter REGEX] [--list]
#include <QApplication>
#include <iostream>
#include <regex>
#include <sstream>

#include "app/cli/command.h"
#include "core/bench/bench.h"
#include "core/bench/frontier_plot.h"
#include "core/io/image_io.h"
#include "core/util/json_io.h"
#include "hardware/batch/batch_bench.h"
#include "hardware/camera/camera_bench.h"
#include "hardware/capture/capture_bench.h"
#include "hardware/led/led_bench.h"
#include "ui/gui_bench.h"

namespace skin::cli {
namespace {

// Numbers to 4 significant digits, objects (percentiles) recursively, strings as they are.
std::string compact(const nlohmann::json& v) {
  if (v.is_number()) return formatNumber(v.get<double>(), 4);
  if (v.is_string()) return v.get<std::string>();
  std::ostringstream s;
  if (v.is_object()) {
    s << "{";
    bool first = true;
    for (const auto& [k, x] : v.items()) {
      s << (first ? "" : " ") << k << "=" << compact(x);
      first = false;
    }
    s << "}";
  } else if (v.is_array()) {
    s << "[";
    for (std::size_t i = 0; i < v.size(); ++i) s << (i ? "," : "") << compact(v[i]);
    s << "]";
  } else {
    s << v.dump();
  }
  return s.str();
}

nlohmann::json runBench(const Args& args) {
  std::regex filter;
  try {
    filter = std::regex(args.get("filter").value_or(".*"));
  } catch (const std::regex_error& e) {
    throw UsageError("--filter: invalid regular expression '" + args.value("filter") + "'");
  }
  bench::Options options;
  options.quick = args.has("quick");
  options.log = [](const std::string& line) { std::cerr << "bench: " << line << "\n"; };
  std::vector<bench::Case> all = bench::allCases();
  for (auto& c : led::benchCases()) all.push_back(std::move(c));
  for (auto& c : camera::benchCases()) all.push_back(std::move(c));
  for (auto& c : capture::benchCases()) all.push_back(std::move(c));
  for (auto& c : batch::benchCases()) all.push_back(std::move(c));
  for (auto& c : ui::benchCases()) all.push_back(std::move(c));
  std::vector<const bench::Case*> selected;
  for (const auto& c : all)
    if (std::regex_search(c.name, filter)) selected.push_back(&c);
  if (selected.empty())
    throw UsageError("--filter matches no bench case (see 'skinstudio bench --list')");
  nlohmann::json cases = nlohmann::json::array();
  if (args.has("list")) {
    for (const auto* c : selected)
      cases.push_back({{"name", c->name}, {"description", c->description}});
    return {{"cases", cases}, {"quick", options.quick}};
  }
  // Before any case: the hardware cases would make a plain QCoreApplication, the GUI cases need a
  // QApplication, and a process has one.
  const auto app = ui::ensureBenchApplication();
  // Measured first, on an idle machine, so that it is comparable between runs.
  const nlohmann::json machine = bench::machineReference();
  for (const auto* c : selected)
    for (const auto& r : c->run(options))
      cases.push_back({{"name", r.name},
                       {"params", r.params},
                       {"accuracy", r.accuracy},
                       {"seconds", r.seconds},
                       {"extra", r.extra}});
  return {{"cases", cases}, {"quick", options.quick}, {"machine", machine}};
}

std::string benchText(const nlohmann::json& r) {
  std::ostringstream out;
  if (r.contains("machine")) {
    const auto& m = r["machine"];
    out << "machine  cpu=" << m["cpu"].get<std::string>() << " threads=" << m["threads"].get<int>()
        << " | lab_ns_per_call=" << compact(m["lab_ns_per_call"])
        << " memory_latency_ns=" << compact(m["memory_latency_ns"]) << "\n";
  }
  for (const auto& c : r["cases"]) {
    out << c["name"].get<std::string>();
    if (!c.contains("params")) {
      out << "  " << c["description"].get<std::string>() << "\n";
      continue;
    }
    out << "  ";
    for (const auto& [k, v] : c["params"].items()) out << k << "=" << compact(v) << " ";
    out << "|";
    for (const auto& [k, v] : c["accuracy"].items()) out << " " << k << "=" << compact(v);
    out << " | " << formatNumber(c["seconds"].get<double>(), 4) << " s";
    for (const auto& [k, v] : c["extra"].items()) out << " " << k << "=" << compact(v);
    out << "\n";
  }
  return out.str();
}

nlohmann::json runBenchPlot(const Args& a) {
  a.requireSafeOutput({});
  const std::string input = a.positional()[0], output = a.value("output");
  const Image plot =
      bench::plotFrontier(readJsonFile(input), static_cast<int>(a.wholeNumber("width", 400, 8000)),
                          static_cast<int>(a.wholeNumber("height", 200, 8000)));
  writeImage(output, plot, PixelFormat::UInt8);
  return {{"output", output}, {"from", input}, {"size", {plot.width, plot.height}}};
}

}  // namespace

std::vector<Command> benchCommands() {
  return {{{"bench"},
           "run the accuracy-beside-time bench cases",
           "",
           "Each case prints what it varied, an accuracy measure and the median time of several "
           "runs. --quick uses smaller batches and fewer repeats. The first line says what the "
           "machine is and how fast it runs two fixed workloads (a CIELAB conversion and a "
           "memory-latency walk), so that figures from different machines can be compared.",
           {{"quick", "", "smaller batches, fewer repeats", ""},
            {"filter", "REGEX", "run only cases whose name matches", ""},
            {"list", "", "list the cases without running them", ""}},
           0,
           0,
           runBench,
           benchText},
          {{"bench", "plot"},
           "draw fit.frontier results: W27 dE00 against time, Pareto-optimal settings marked",
           "RESULTS.json",
           "RESULTS.json is what `skinstudio bench --json --filter fit.frontier` printed. The "
           "PNG has one panel per input noise, both axes logarithmic.",
           {{"width", "PX", "image width", "1400"},
            {"height", "PX", "image height", "640"},
            {"output", "FILE", "the PNG to write", "", 'o'}},
           1,
           1,
           runBenchPlot,
           {}}};
}

}  // namespace skin::cli
