// skinstudio bench [--quick] [--json] [--filter REGEX] [--list]
#include <iostream>
#include <regex>
#include <sstream>

#include "app/cli/command.h"
#include "core/bench/bench.h"

namespace skin::cli {
namespace {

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
  nlohmann::json cases = nlohmann::json::array();
  std::size_t matched = 0;
  for (const auto& c : bench::allCases()) {
    if (!std::regex_search(c.name, filter)) continue;
    ++matched;
    if (args.has("list")) {
      cases.push_back({{"name", c.name}, {"description", c.description}});
      continue;
    }
    for (const auto& r : c.run(options))
      cases.push_back({{"name", r.name},
                       {"params", r.params},
                       {"accuracy", r.accuracy},
                       {"seconds", r.seconds},
                       {"extra", r.extra}});
  }
  if (matched == 0)
    throw UsageError("--filter matches no bench case (see 'skinstudio bench --list')");
  return {{"cases", cases}, {"quick", options.quick}};
}

std::string benchText(const nlohmann::json& r) {
  std::ostringstream out;
  for (const auto& c : r["cases"]) {
    out << c["name"].get<std::string>();
    if (!c.contains("params")) {
      out << "  " << c["description"].get<std::string>() << "\n";
      continue;
    }
    out << "  ";
    for (const auto& [k, v] : c["params"].items()) out << k << "=" << v.dump() << " ";
    out << "|";
    for (const auto& [k, v] : c["accuracy"].items())
      out << " " << k << "="
          << (v.is_number() ? formatNumber(v.get<double>(), 4) : v.get<std::string>());
    out << " | " << formatNumber(c["seconds"].get<double>(), 4) << " s";
    for (const auto& [k, v] : c["extra"].items())
      out << " " << k << "=" << (v.is_number() ? formatNumber(v.get<double>(), 4) : v.dump());
    out << "\n";
  }
  return out.str();
}

}  // namespace

std::vector<Command> benchCommands() {
  return {{{"bench"},
           "run the accuracy-beside-time bench cases",
           "",
           "Each case prints what it varied, an accuracy measure and the median time of several "
           "runs. --quick uses smaller batches and fewer repeats.",
           {{"quick", "", "smaller batches, fewer repeats", ""},
            {"filter", "REGEX", "run only cases whose name matches", ""},
            {"list", "", "list the cases without running them", ""}},
           0,
           0,
           runBench,
           benchText}};
}

}  // namespace skin::cli
