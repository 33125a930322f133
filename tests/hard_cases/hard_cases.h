#pragma once
// The hard-case table (docs/hard-cases.md): every formula and reader tried at its extremes, with
// what a user should get and what the code gives. test_hard_cases runs every case, fails on any
// that does not hold, and fails when the committed table is not the one the cases generate
// (SKIN_UPDATE_HARD_CASES=1 rewrites it). Each area keeps its cases in a file of its own.
#include <QStringList>
#include <filesystem>
#include <functional>
#include <initializer_list>
#include <string>
#include <string_view>
#include <vector>

namespace skin::hard {

struct Outcome {
  bool holds = false;
  std::string observed;  // deterministic text: no temporary paths, a few significant digits
};

struct Case {
  std::string subject;   // the formula, option or reader ("diffuse Fresnel Fdr(η)", "LUT reader")
  std::string extreme;   // what was tried ("η = 5", "header nested 100 000 deep")
  std::string expected;  // what a user should get ("error naming layers.eta_top", "R ≤ 1")
  std::function<Outcome()> run;
};

// A scratch folder shared by the cases of one run; paths inside it print as "DIR/…".
const std::filesystem::path& scratchDir();

// Holds when `action` throws skin::Error whose message contains every needle; the observed text
// is "error: <message>" with the scratch folder's path replaced by "DIR".
Outcome errorContaining(const std::function<void()>& action,
                        std::initializer_list<std::string_view> needles);

// Holds when `value` is finite and within [lo, hi]; observed: the value to `digits` digits.
Outcome within(double value, double lo, double hi, int digits = 6);

// Holds when `action` returns without throwing; the observed text is what it returns.
Outcome succeeds(const std::function<std::string()>& action);

// Runs the skinstudio binary; holds when it exits with `code` and the first line of stderr
// contains `needle`. Observed: the exit code and that line, the scratch folder as "DIR".
Outcome runCli(const QStringList& args, int code, std::string_view needle);

// A number to `digits` significant digits, as the table prints it.
std::string formatNumber(double value, int digits = 6);

// The cases of each area (tests/hard_cases/<area>.cpp).
std::vector<Case> modelCases();
std::vector<Case> colorCases();
std::vector<Case> fitCases();
std::vector<Case> calibCases();
std::vector<Case> readerCases();

}  // namespace skin::hard
