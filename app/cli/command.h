#pragma once
// The CLI contract (docs/cli.md): `skinstudio <command> [options]`; every command has --help and
// --json; with --json exactly one JSON object goes to stdout; errors are one line on stderr and
// a non-zero exit (1: the work failed, 2: the command line was wrong).
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "core/io/image_io.h"
#include "core/io/map_bundle.h"
#include "core/lut/lut.h"
#include "core/rig/rig_profile.h"
#include "core/sim/scene.h"
#include "core/util/error.h"

namespace skin::cli {

struct Option {
  std::string name;       // without the leading "--"
  std::string valueName;  // empty: a flag without a value
  std::string help;
  std::string defaultValue;  // shown in --help; empty: none
  char shortName = 0;        // e.g. 'o' for -o
};

class Args {
 public:
  bool has(const std::string& name) const { return values_.count(name) > 0; }
  // The option's value, or its declared default; nullopt if neither.
  std::optional<std::string> get(const std::string& name) const;
  std::string value(const std::string& name) const;  // throws UsageError when absent
  double number(const std::string& name) const;      // throws UsageError naming the option
  // A whole number within [lo, hi]; throws UsageError naming the option otherwise.
  double wholeNumber(const std::string& name, double lo, double hi) const;
  const std::vector<std::string>& positional() const { return positional_; }
  // Checks an `output` file option before any work: it must be a writable target (not a
  // device, FIFO, folder or link: requireWritableTarget) and not the same file as one of the
  // `inputs` options that are set or a positional argument (a run never overwrites what it
  // reads). Throws skin::Error naming the file.
  void requireSafeOutput(std::initializer_list<const char*> inputs,
                         const char* output = "output") const;
  double positionalNumber(std::size_t i, const std::string& what) const;
  bool json() const { return has("json"); }

 private:
  friend struct Command;
  std::map<std::string, std::string> values_;
  std::map<std::string, std::string> defaults_;
  std::vector<std::string> positional_;
};

// Thrown for a wrong command line (exit 2); skin::Error is a failed run (exit 1).
struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// A run that failed but has a report to show (a verification with problems, an interrupted
// capture): the dispatcher prints the report as a success would (JSON with --json), then the
// message as the error line, and exits 1.
class FailedWithReport : public Error {
 public:
  FailedWithReport(const std::string& message, nlohmann::json report)
      : Error(message), report_(std::move(report)) {}
  const nlohmann::json& report() const { return report_; }

 private:
  nlohmann::json report_;
};

struct Command {
  std::vector<std::string> path;  // {"color", "convert"}
  std::string summary;
  std::string usage;        // the positional part, e.g. "V1 V2 V3"
  std::string description;  // longer help text
  std::vector<Option> options;
  std::size_t minPositional = 0;
  std::size_t maxPositional = 0;
  // Returns the JSON result; the dispatcher prints it (--json) or calls `text` for humans.
  std::function<nlohmann::json(const Args&)> run;
  std::function<std::string(const nlohmann::json&)> text;

  std::string name() const;
  std::string helpText() const;
  Args parse(const std::vector<std::string>& tokens) const;
};

std::vector<Command> allCommands();
int dispatch(int argc, char** argv);
// The manual page (roff) of the commands: `skinstudio --man`, installed as skinstudio(1).
std::string manPage(const std::vector<Command>& commands);

// Per-area registrations.
std::vector<Command> colorCommands();
std::vector<Command> spectrumCommands();
std::vector<Command> benchCommands();
std::vector<Command> modelCommands();
std::vector<Command> fitCommands();
std::vector<Command> ledCommands();
std::vector<Command> simCommands();
std::vector<Command> calibCommands();
std::vector<Command> nnCommands();
std::vector<Command> cameraCommands();
std::vector<Command> guiCommands();
std::vector<Command> captureCommands();
std::vector<Command> batchCommands();

// The rig-profile option shared by the fitting and LED commands, and the profile it names (the
// shipped default without it).
extern const Option kRig;
RigProfile rigProfileOf(const Args& a);
// The model-configuration option and the model it names; the LUT for a condition (--lut FILE,
// checked, or the cached default), with where it came from in `provenance`.
extern const Option kConfig;
SkinModel modelOf(const Args& a);
Lut lutFor(const Args& a, const SkinModel& model, const RigProfile& rig,
           const std::string& condition, nlohmann::json& provenance);

// The model configuration a bundle was computed with (the defaults when it records none).
SkinModelConfig bundleModelConfig(const MapBundle& maps, const std::string& path);
// Writes a linear-sRGB image by the extension: EXR as is (float, every channel), PNG/JPEG
// display sRGB 8-bit, TIFF display sRGB 16-bit (R, G, B only), with `metadata` (JSON, its
// "encoding" filled in) in the header. Returns the encoding ("linear-srgb" or "srgb"); other
// extensions throw naming the file.
std::string writeLinearOrDisplay(const std::filesystem::path& out, Image img,
                                 nlohmann::json metadata);
std::vector<Command> renderCommands();

// Formatting helpers shared by the command files.
nlohmann::json vec3Json(double a, double b, double c);
std::string formatNumber(double v, int precision = 6);
// v if it is a whole number within [lo, hi], else a UsageError naming `what`.
double requireWholeNumber(double v, double lo, double hi, const std::string& what);
// The simulator's --effects list ("noise,clipping"; "none"); a UsageError names a bad one.
std::set<Effect> effectsOf(const Args& a);
// "a,b,,c" → {"a", "b", "c"} (empty items dropped).
std::vector<std::string> splitList(const std::string& text);

}  // namespace skin::cli
