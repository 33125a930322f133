#include "app/cli/command.h"

#include <charconv>
#include <cmath>
#include <iostream>
#include <sstream>

#include "core/jobs/job.h"
#include "core/util/atomic_file.h"
#include "core/util/error.h"
#include "core/util/json_io.h"
#include "hardware/runtime_info.h"

namespace skin::cli {
namespace {

bool looksLikeNumber(const std::string& s) {
  double v;
  const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  return ec == std::errc() && ptr == s.data() + s.size();
}

double parseNumber(const std::string& text, const std::string& what) {
  double v;
  const auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
  if (ec != std::errc() || ptr != text.data() + text.size() || text.empty())
    throw UsageError(what + ": '" + text + "' is not a number");
  if (!std::isfinite(v)) throw UsageError(what + ": '" + text + "' is not finite");
  return v;
}

const Option kJson{"json", "", "print one JSON object on stdout", ""};
const Option kHelp{"help", "", "show this help", ""};

std::string topLevelHelp(const std::vector<Command>& commands) {
  std::ostringstream out;
  out << "skinstudio " << SKIN_VERSION
      << " - practical spectral skin measurement and reconstruction\n\n"
         "usage: skinstudio <command> [options]\n"
         "       skinstudio --version [--json]\n"
         "       skinstudio <command> --help\n\n"
         "commands:\n";
  for (const auto& c : commands) {
    std::string n = c.name();
    out << "  " << n << std::string(n.size() < 20 ? 20 - n.size() : 1, ' ') << c.summary << "\n";
  }
  out << "\nWith no command skinstudio starts the desktop application (skinstudio gui).\n"
         "Documentation: docs/cli.md, docs/user-guide.md\n";
  return out.str();
}

// roff text: backslashes escaped, hyphens as minus signs where they are options, and a line
// that starts with a control character protected.
std::string roff(const std::string& text) {
  std::string out;
  bool lineStart = true;
  for (char c : text) {
    if (lineStart && (c == '.' || c == '\'')) out += "\\&";
    lineStart = c == '\n';
    if (c == '\\')
      out += "\\e";
    else if (c == '-')
      out += "\\-";
    else
      out += c;
  }
  return out;
}

}  // namespace

std::string manPage(const std::vector<Command>& commands) {
  std::ostringstream out;
  out << ".TH SKINSTUDIO 1 \"\" \"skinstudio " << SKIN_VERSION << "\" \"User Commands\"\n"
      << ".SH NAME\nskinstudio \\- practical spectral skin measurement and reconstruction\n"
      << ".SH SYNOPSIS\n.B skinstudio\n[\\fIcommand\\fR] [\\fIoptions\\fR]\n.br\n"
      << ".B skinstudio \\-\\-version\n[\\fB\\-\\-json\\fR]\n.br\n"
      << ".B skinstudio\n\\fIcommand\\fR \\fB\\-\\-help\\fR\n"
      << ".SH DESCRIPTION\n"
         "skinstudio captures faces in a multispectral LED sphere with nine cameras (or imports an "
         "Antera 3D patch), estimates per-pixel skin chromophore maps (melanin, melanin blend, "
         "haemoglobin, epidermal haemoglobin) and reconstructs and relights them, after Gitlina et "
         "al., \"Practical Measurement and Reconstruction of Spectral Skin Reflectance\" "
         "(EGSR 2020). With no command it starts the desktop application.\n"
         ".PP\nEvery command takes \\fB\\-\\-help\\fR and \\fB\\-\\-json\\fR (one JSON object on "
         "standard output). Errors are one line on standard error; the exit status is 0 on "
         "success, 1 when the work failed and 2 for a wrong command line.\n"
      << ".SH COMMANDS\n";
  for (const auto& c : commands) {
    out << ".SS \"" << roff("skinstudio " + c.name() + (c.usage.empty() ? "" : " " + c.usage))
        << "\"\n"
        << roff(c.summary) << "\n";
    if (!c.description.empty()) out << ".PP\n" << roff(c.description) << "\n";
    for (const auto& o : c.options) {
      out << ".TP\n.B "
          << roff((o.shortName ? std::string("-") + o.shortName + ", " : std::string()) + "--" +
                  o.name)
          << (o.valueName.empty() ? "" : " \\fI" + roff(o.valueName) + "\\fR") << "\n"
          << roff(o.help);
      if (!o.defaultValue.empty()) out << " (default: " << roff(o.defaultValue) << ")";
      out << "\n";
    }
  }
  out << ".SH FILES\n"
         ".TP\n.I ~/.cache/skinstudio\nLook-up tables built on first use.\n"
         ".TP\n.I /usr/share/doc/skinstudio\nREADME, NOTICE (data attributions), licence, and "
         "examples (the udev rule that keeps the desktop from claiming the rig's cameras).\n"
         ".SH SEE ALSO\n"
         "The documentation in the source tree: docs/cli.md, docs/user-guide.md, "
         "docs/formats.md, docs/rendering.md.\n";
  return out.str();
}

std::optional<std::string> Args::get(const std::string& name) const {
  if (auto it = values_.find(name); it != values_.end()) return it->second;
  if (auto it = defaults_.find(name); it != defaults_.end()) return it->second;
  return std::nullopt;
}

std::string Args::value(const std::string& name) const {
  auto v = get(name);
  if (!v) throw UsageError("missing required option --" + name);
  return *v;
}

double Args::number(const std::string& name) const {
  return parseNumber(value(name), "--" + name);
}

double requireWholeNumber(double v, double lo, double hi, const std::string& what) {
  if (!(v >= lo && v <= hi) || v != std::floor(v))
    throw UsageError(what + " = " + formatNumber(v, 17) + ": expected a whole number in " +
                     formatNumber(lo, 17) + ".." + formatNumber(hi, 17));
  return v;
}

double Args::wholeNumber(const std::string& name, double lo, double hi) const {
  return requireWholeNumber(number(name), lo, hi, "--" + name);
}

void Args::requireSafeOutput(std::initializer_list<const char*> inputs, const char* output) const {
  const auto out = get(output);
  if (!out) return;
  requireWritableTarget(*out);
  for (const char* name : inputs)
    if (const auto in = get(name)) requireNotAnInput(*out, {*in}, std::string("--") + output);
  for (const auto& in : positional_) requireNotAnInput(*out, {in}, std::string("--") + output);
}

double Args::positionalNumber(std::size_t i, const std::string& what) const {
  if (i >= positional_.size()) throw UsageError("missing " + what);
  return parseNumber(positional_[i], what);
}

std::string Command::name() const {
  std::string n;
  for (const auto& p : path) n += (n.empty() ? "" : " ") + p;
  return n;
}

std::string Command::helpText() const {
  std::ostringstream out;
  out << "usage: skinstudio " << name();
  if (!options.empty()) out << " [options]";
  if (!usage.empty()) out << " " << usage;
  out << "\n\n" << summary << "\n";
  if (!description.empty()) out << "\n" << description << "\n";
  out << "\noptions:\n";
  std::vector<Option> all = options;
  all.push_back(kJson);
  all.push_back(kHelp);
  for (const auto& o : all) {
    std::string left = (o.shortName ? std::string("-") + o.shortName + ", " : std::string()) +
                       "--" + o.name + (o.valueName.empty() ? "" : " " + o.valueName);
    out << "  " << left << std::string(left.size() < 28 ? 28 - left.size() : 1, ' ') << o.help;
    if (!o.defaultValue.empty()) out << " (default: " << o.defaultValue << ")";
    out << "\n";
  }
  return out.str();
}

Args Command::parse(const std::vector<std::string>& tokens) const {
  Args args;
  for (const auto& o : options)
    if (!o.defaultValue.empty()) args.defaults_[o.name] = o.defaultValue;
  for (std::size_t i = 0; i < tokens.size(); ++i) {
    const std::string& t = tokens[i];
    // Negative numbers (-79.77) are values, not options.
    if (t.size() > 1 && t[0] == '-' && !looksLikeNumber(t)) {
      if (t == "-h") {
        args.values_["help"] = "";
        continue;
      }
      std::string key, val;
      if (t.rfind("--", 0) == 0) {
        key = t.substr(2);
      } else {
        for (const auto& o : options)
          if (t.size() == 2 && o.shortName == t[1]) key = o.name;
        if (key.empty()) throw UsageError("unknown option '" + t + "' for '" + name() + "'");
      }
      bool inlineValue = false;
      if (auto eq = key.find('='); eq != std::string::npos) {
        val = key.substr(eq + 1);
        key = key.substr(0, eq);
        inlineValue = true;
      }
      const Option* spec = nullptr;
      for (const auto& o : options)
        if (o.name == key) spec = &o;
      if (key == "json") spec = &kJson;
      if (key == "help") spec = &kHelp;
      if (!spec)
        throw UsageError("unknown option '--" + key + "' for '" + name() + "' (see --help)");
      if (spec->valueName.empty()) {
        if (inlineValue) throw UsageError("option --" + key + " takes no value");
        args.values_[key] = "";
      } else {
        if (!inlineValue) {
          if (i + 1 >= tokens.size())
            throw UsageError("option --" + key + " needs a value " + spec->valueName);
          val = tokens[++i];
        }
        args.values_[key] = val;
      }
      continue;
    }
    args.positional_.push_back(t);
  }
  if (args.has("help")) return args;
  if (args.positional_.size() < minPositional || args.positional_.size() > maxPositional) {
    std::ostringstream msg;
    msg << "'" << name() << "' expects ";
    if (minPositional == maxPositional)
      msg << minPositional;
    else
      msg << minPositional << " to " << maxPositional;
    msg << " argument" << (maxPositional == 1 ? "" : "s")
        << (usage.empty() ? "" : " (" + usage + ")") << ", got " << args.positional_.size();
    throw UsageError(msg.str());
  }
  return args;
}

std::vector<Command> allCommands() {
  std::vector<Command> all;
  for (auto* group : {&colorCommands, &spectrumCommands, &modelCommands, &fitCommands, &ledCommands,
                      &simCommands, &calibCommands, &nnCommands, &cameraCommands, &captureCommands,
                      &batchCommands, &renderCommands, &benchCommands, &guiCommands})
    for (auto& c : (*group)()) all.push_back(std::move(c));
  return all;
}

const Option kRig{"rig", "FILE", "rig profile JSON (default: the shipped profile)", ""};

RigProfile rigProfileOf(const Args& a) {
  return a.get("rig") ? RigProfile::load(*a.get("rig")) : RigProfile{};
}

nlohmann::json vec3Json(double a, double b, double c) {
  return nlohmann::json::array({a, b, c});
}

std::vector<std::string> splitList(const std::string& text) {
  std::vector<std::string> out;
  std::size_t start = 0;
  while (start <= text.size()) {
    const std::size_t comma = std::min(text.find(',', start), text.size());
    if (comma > start) out.push_back(text.substr(start, comma - start));
    start = comma + 1;
  }
  return out;
}

std::string formatNumber(double v, int precision) {
  std::ostringstream out;
  out.precision(precision);
  out << v;
  return out.str();
}

int dispatch(int argc, char** argv) {
  std::vector<std::string> tokens(argv + 1, argv + argc);
  const std::vector<Command> commands = allCommands();
  const bool json = std::find(tokens.begin(), tokens.end(), "--json") != tokens.end();
  try {
    if (tokens.empty()) tokens = {"gui"};  // the desktop application
    if (tokens[0] == "--help" || tokens[0] == "-h" || tokens[0] == "help") {
      std::cout << topLevelHelp(commands);
      return 0;
    }
    if (tokens[0] == "--man") {  // the manual page, generated from this table (roff)
      std::cout << manPage(commands);
      return 0;
    }
    if (tokens[0] == "--version") {
      if (json) {
        std::cout << jsonText({{"version", SKIN_VERSION}, {"qt", hardware::qtRuntimeVersion()}})
                  << "\n";
      } else {
        std::cout << "skinstudio " << SKIN_VERSION << "\n";
      }
      return 0;
    }
    // The longest command path that matches the leading tokens.
    const Command* match = nullptr;
    for (const auto& c : commands) {
      if (c.path.size() > tokens.size()) continue;
      if (!std::equal(c.path.begin(), c.path.end(), tokens.begin())) continue;
      if (!match || c.path.size() > match->path.size()) match = &c;
    }
    if (!match) {
      // A group name alone ("color") lists its commands.
      std::string group = tokens[0];
      std::ostringstream list;
      for (const auto& c : commands)
        if (c.path[0] == group) list << "  " << c.name() << "  " << c.summary << "\n";
      if (!list.str().empty() && (tokens.size() == 1 || tokens[1] == "--help")) {
        std::cout << "usage: skinstudio " << group << " <command> [options]\n\n" << list.str();
        return tokens.size() == 1 ? 2 : 0;
      }
      throw UsageError("unknown command '" + group +
                       (tokens.size() > 1 && !list.str().empty() ? " " + tokens[1] : "") +
                       "' (see 'skinstudio --help')");
    }
    const std::vector<std::string> rest(tokens.begin() + static_cast<long>(match->path.size()),
                                        tokens.end());
    const Args args = match->parse(rest);
    if (args.has("help")) {
      std::cout << match->helpText();
      return 0;
    }
    const auto print = [&](const nlohmann::json& result) {
      // jsonText: a non-UTF-8 path in a result prints as U+FFFD instead of failing after the
      // command has done its work.
      if (args.json())
        std::cout << jsonText(result) << "\n";
      else
        std::cout << (match->text ? match->text(result) : jsonText(result, 2) + "\n");
    };
    (void)hardwareThreads();  // a wrong SKINSTUDIO_THREADS is named before any work
    try {
      print(match->run(args));
    } catch (const FailedWithReport& e) {
      print(e.report());
      std::cout.flush();
      throw;
    }
    return 0;
  } catch (const UsageError& e) {
    std::cerr << "skinstudio: " << e.what() << "\n";
    return 2;
  } catch (const Error& e) {
    std::cerr << "skinstudio: error: " << e.what() << "\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "skinstudio: internal error: " << e.what() << "\n";
    return 1;
  }
}

}  // namespace skin::cli
