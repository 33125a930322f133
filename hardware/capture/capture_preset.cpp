#include "hardware/capture/capture_preset.h"

#include <cctype>
#include <fstream>
#include <set>

#include "core/util/error.h"
#include "core/util/json_io.h"
#include "hardware/led/protocol.h"

namespace skin::capture {

namespace {

constexpr const char* kFormat = "skinstudio-capture-preset";

CaptureStep presetStep(const std::string& light, const std::string& role, const std::string& preset,
                       const std::string& prompt = {}) {
  CaptureStep s;
  s.light = light;
  s.role = role;
  s.setting.preset = preset;
  s.prompt = prompt;
  return s;
}

bool validToken(const std::string& t) {
  if (t.empty() || t.size() > 32) return false;
  for (char c : t)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '-')) return false;
  return true;
}

}  // namespace

std::vector<std::string> CapturePreset::builtInNames() {
  return {"two-light", "two-light-chart", "chart-calibration"};
}

CapturePreset CapturePreset::builtIn(const std::string& name) {
  CapturePreset p;
  p.name = name;
  const std::string chartPrompt = "hold the colour chart in front of the subject's face";
  if (name == "two-light" || name == "two-light-chart") {
    if (name == "two-light-chart")
      p.steps.push_back(presetStep("chart", "chart", "d65m", chartPrompt));
    p.steps.push_back(presetStep("d65m", "broadband", "d65m"));
    p.steps.push_back(presetStep("d65m-blue", "blue-mix", "d65m-blue"));
    return p;
  }
  if (name == "chart-calibration") {
    // Appendix A: the chart under each LED alone at three drive levels.
    for (const char* led : led::kChannels)
      for (int percent : {25, 50, 100}) {
        CaptureStep s;
        s.light = concat(led, "-", percent);
        s.role = "calibration";
        s.setting.weights = {{led, percent / 100.0}};
        p.steps.push_back(s);
      }
    p.steps.front().prompt = chartPrompt;
    return p;
  }
  std::string list;
  for (const auto& n : builtInNames()) list += (list.empty() ? "" : ", ") + n;
  fail("capture preset '", name, "': not a file and not a built-in preset (", list, ")");
}

CapturePreset CapturePreset::load(const std::string& fileOrName) {
  std::error_code ec;
  if (!std::filesystem::exists(fileOrName, ec)) return builtIn(fileOrName);
  const nlohmann::json j = readJsonFile(fileOrName);
  return interpretJson(fileOrName, [&] { return fromJson(j, fileOrName); });
}

CapturePreset CapturePreset::fromJson(const nlohmann::json& j, const std::string& source) {
  auto bad = [&](const std::string& key, const std::string& why) -> Error {
    return Error(concat(source, ": '", key, "': ", why));
  };
  if (!j.is_object()) throw Error(source + ": expected a JSON object");
  if (j.value("format", "") != kFormat) throw bad("format", concat("expected \"", kFormat, "\""));
  if (j.value("version", 0) != 1) throw bad("version", "this build reads version 1");
  static const std::set<std::string> known = {
      "format",    "version",           "name",     "trigger", "files_per_camera",
      "settle_ms", "expected_file_mib", "exposure", "steps"};
  for (const auto& [key, value] : j.items())
    if (!known.count(key)) throw bad(key, "unknown key");
  CapturePreset p;
  try {
    p.name = j.value("name", std::string("custom"));
    const std::string trigger = j.value("trigger", std::string(camera::triggerName(p.trigger)));
    const auto parsed = camera::parseTrigger(trigger);
    if (!parsed) throw bad("trigger", concat("expected software or hardware, got '", trigger, "'"));
    p.trigger = *parsed;
    p.filesPerCamera = j.value("files_per_camera", p.filesPerCamera);
    p.settleMs = j.value("settle_ms", p.settleMs);
    p.expectedFileMiB = j.value("expected_file_mib", p.expectedFileMiB);
    if (j.contains("exposure")) {
      const auto& e = j["exposure"];
      p.exposure.maxClippedFraction =
          e.value("max_clipped_fraction", p.exposure.maxClippedFraction);
      p.exposure.minP99 = e.value("min_p99", p.exposure.minP99);
    }
  } catch (const nlohmann::json::exception& e) {
    throw Error(concat(source, ": ", e.what()));
  }
  p.checkSettings(source);
  if (!j.contains("steps") || !j["steps"].is_array() || j["steps"].empty())
    throw bad("steps", "a non-empty list of steps");
  std::set<std::string> tokens;
  for (std::size_t i = 0; i < j["steps"].size(); ++i) {
    const auto& s = j["steps"][i];
    const std::string where = concat("steps[", i, "]");
    if (!s.is_object()) throw bad(where, "expected an object");
    CaptureStep step;
    step.light = s.value("light", "");
    if (!validToken(step.light))
      throw bad(where + ".light", "a file-name token of letters, digits and '-' (1..32)");
    if (!tokens.insert(step.light).second)
      throw bad(where + ".light", "repeated: '" + step.light + "'");
    step.role = s.value("role", "calibration");
    static const std::set<std::string> roles = {"broadband", "blue-mix", "chart", "calibration"};
    if (!roles.count(step.role))
      throw bad(where + ".role",
                "broadband, blue-mix, chart or calibration, got '" + step.role + "'");
    step.prompt = s.value("prompt", "");
    if (s.contains("preset")) {
      step.setting.preset = s["preset"].get<std::string>();
      if (step.setting.preset != "d65m" && step.setting.preset != "d65m-blue")
        throw bad(where + ".preset", "d65m or d65m-blue, got '" + step.setting.preset + "'");
    } else if (s.contains("weights") && s["weights"].is_object() && !s["weights"].empty()) {
      for (const auto& [name, w] : s["weights"].items()) {
        bool knownLed = false;
        for (const char* c : led::kChannels) knownLed = knownLed || name == c;
        if (!knownLed) throw bad(where + ".weights." + name, "not an LED of the sphere");
        if (!w.is_number() || w.get<double>() < 0 || w.get<double>() > 1)
          throw bad(where + ".weights." + name, "a weight in 0..1");
        step.setting.weights[name] = w.get<double>();
      }
    } else {
      throw bad(where, "needs \"preset\" or a non-empty \"weights\" object");
    }
    p.steps.push_back(step);
  }
  p.check(source);
  return p;
}

void CapturePreset::checkSettings(const std::string& source) const {
  auto bad = [&](const std::string& key, const std::string& why) -> Error {
    return Error(concat(source, ": '", key, "': ", why));
  };
  if (filesPerCamera < 1 || filesPerCamera > 2) throw bad("files_per_camera", "1 or 2");
  if (settleMs < 0 || settleMs > 5000) throw bad("settle_ms", "0..5000");
  if (!(expectedFileMiB > 0 && expectedFileMiB < 1e6)) throw bad("expected_file_mib", "> 0");
  if (!(exposure.maxClippedFraction >= 0 && exposure.maxClippedFraction <= 1))
    throw bad("exposure.max_clipped_fraction", "0..1");
  if (!(exposure.minP99 >= 0 && exposure.minP99 <= 1)) throw bad("exposure.min_p99", "0..1");
}

void CapturePreset::check(const std::string& source) const {
  checkSettings(source);
  auto bad = [&](const std::string& key, const std::string& why) -> Error {
    return Error(concat(source, ": '", key, "': ", why));
  };
  if (steps.empty()) throw bad("steps", "a non-empty list of steps");
  std::set<std::string> tokens;
  static const std::set<std::string> roles = {"broadband", "blue-mix", "chart", "calibration"};
  for (std::size_t i = 0; i < steps.size(); ++i) {
    const CaptureStep& step = steps[i];
    const std::string where = concat("steps[", i, "]");
    if (!validToken(step.light))
      throw bad(where + ".light", "a file-name token of letters, digits and '-' (1..32)");
    if (!tokens.insert(step.light).second)
      throw bad(where + ".light", "repeated: '" + step.light + "'");
    if (!roles.count(step.role))
      throw bad(where + ".role",
                "broadband, blue-mix, chart or calibration, got '" + step.role + "'");
    if (step.setting.preset.empty() && step.setting.weights.empty())
      throw bad(where, "needs \"preset\" or a non-empty \"weights\" object");
    for (const auto& [channel, w] : step.setting.weights)
      if (!(w >= 0 && w <= 1)) throw bad(where + ".weights." + channel, "a weight in 0..1");
  }
}

nlohmann::json CapturePreset::toJson() const {
  nlohmann::json list = nlohmann::json::array();
  for (const auto& s : steps) {
    nlohmann::json step = {{"light", s.light}, {"role", s.role}};
    if (!s.setting.preset.empty())
      step["preset"] = s.setting.preset;
    else
      step["weights"] = s.setting.weights;
    if (!s.prompt.empty()) step["prompt"] = s.prompt;
    list.push_back(step);
  }
  return {{"format", kFormat},
          {"version", 1},
          {"name", name},
          {"trigger", camera::triggerName(trigger)},
          {"files_per_camera", filesPerCamera},
          {"settle_ms", settleMs},
          {"expected_file_mib", expectedFileMiB},
          {"exposure",
           {{"max_clipped_fraction", exposure.maxClippedFraction}, {"min_p99", exposure.minP99}}},
          {"steps", list}};
}

int CapturePreset::stepIndex(const std::string& light) const {
  for (std::size_t i = 0; i < steps.size(); ++i)
    if (steps[i].light == light) return static_cast<int>(i);
  return -1;
}

}  // namespace skin::capture
