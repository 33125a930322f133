#include "hardware/batch/batch_plan.h"

#include <algorithm>
#include <map>
#include <set>

#include "core/maps/pixels.h"
#include "core/rig/rig_profile.h"
#include "core/util/atomic_file.h"
#include "core/util/json_io.h"
#include "core/util/sha256.h"

namespace skin::batch {

namespace fs = std::filesystem;

namespace {

// Ids go into Slurm scripts and file names: letters, digits and . _ - + / only.
bool safeId(const std::string& s) {
  if (s.empty() || s.size() > 256) return false;
  return std::all_of(s.begin(), s.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_' || c == '-' ||
           c == '+' || c == '/';
  });
}

// A path a unit may read or write: relative, inside its session folder, written the one way
// (no "a//b", "a/./b" or trailing "/": two spellings of one file would pass the one-writer check).
bool insideSession(const std::string& p) {
  if (p.empty() || p.size() > kMaxPlanText || p.find('\0') != std::string::npos) return false;
  const fs::path path(p);
  if (path.is_absolute() || path.lexically_normal().generic_string() != p || p.back() == '/')
    return false;
  return std::none_of(path.begin(), path.end(),
                      [](const fs::path& part) { return part == ".." || part == "."; });
}

// An output: a file under batch/, not in the records folder.
bool validOutput(const std::string& p) {
  if (!insideSession(p)) return false;
  const fs::path path(p);
  auto part = path.begin();
  if (part == path.end() || *part != kOutputFolder) return false;
  ++part;
  return part != path.end() && *part != ".units";
}

void checkUnitShape(const PlanUnit& u, const std::string& where) {
  if (!safeId(u.id)) fail(where, ": id '", u.id, "' must be letters, digits and . _ - + /");
  if (u.args.empty() || u.args.size() > kMaxUnitArgs)
    fail(where, ": args must hold 1 to ", kMaxUnitArgs, " arguments");
  if (std::count(u.args.begin(), u.args.end(), kOutputPlaceholder) != 1)
    fail(where, ": args must name the output once as ", kOutputPlaceholder);
  for (const auto& a : u.args)
    if (a.size() > kMaxPlanText || a.find('\0') != std::string::npos)
      fail(where, ": an argument is longer than ", kMaxPlanText, " characters");
  if (u.args.front() == "batch") fail(where, ": a unit cannot run batch commands");
  if (!validOutput(u.output))
    fail(where, ": output '", u.output, "' must be a file's relative path under ", kOutputFolder,
         "/ (not in ", kOutputFolder, "/.units)");
  if (u.inputs.size() > kMaxUnitInputs) fail(where, ": more than ", kMaxUnitInputs, " inputs");
  if (u.after.size() > kMaxUnitAfter) fail(where, ": waits for more than ", kMaxUnitAfter);
  for (const auto& in : u.inputs) {
    if (in.path == u.output) fail(where, ": reads its own output ", u.output);
    if (!insideSession(in.path))
      fail(where, ": input '", in.path, "' must be a relative path inside the session");
    if (in.sha256.empty() == in.from.empty())
      fail(where, ": input '", in.path, "' needs either sha256 or from");
  }
  if (u.pixels < 0) fail(where, ": pixels must not be negative");
}

// Depth-first search for a cycle in `after`, with an explicit stack (a chain of 100 000 units
// would overflow the call stack); throws naming the cycle ("a → b → a").
void refuseCycles(const std::vector<PlanUnit>& units, const std::map<std::string, std::size_t>& at,
                  const std::string& source) {
  std::vector<int> mark(units.size(), 0);                 // 0 new, 1 on the path, 2 finished
  std::vector<std::pair<std::size_t, std::size_t>> path;  // unit, next dependency to visit
  for (std::size_t root = 0; root < units.size(); ++root) {
    if (mark[root] != 0) continue;
    mark[root] = 1;
    path.push_back({root, 0});
    while (!path.empty()) {
      auto& [i, next] = path.back();
      if (next == units[i].after.size()) {
        mark[i] = 2;
        path.pop_back();
        continue;
      }
      const std::string& dep = units[i].after[next++];
      const std::size_t j = at.at(dep);
      if (mark[j] == 1) {
        std::string cycle;
        bool on = false;
        for (const auto& step : path) {
          on = on || units[step.first].id == dep;
          if (on) cycle += units[step.first].id + " → ";
        }
        fail(source, ": the units wait for each other in a cycle: ", cycle, dep);
      }
      if (mark[j] == 0) {
        mark[j] = 1;
        path.push_back({j, 0});
      }
    }
  }
}

}  // namespace

void checkPlan(const Plan& plan, const std::string& source) {
  if (plan.units.size() > kMaxPlanUnits) fail(source, ": more than ", kMaxPlanUnits, " units");
  std::set<std::string> sessionNames;
  for (const auto& s : plan.sessions) {
    if (!safeId(s.name) || s.name.find('/') != std::string::npos)
      fail(source, ": session name '", s.name, "' must be letters, digits and . _ - +");
    if (!sessionNames.insert(s.name).second)
      fail(source, ": two sessions are named '", s.name, "'");
    if (!s.path.is_absolute()) fail(source, ": session ", s.name, ": path must be absolute");
  }
  std::map<std::string, std::size_t> at;
  std::set<std::pair<std::string, std::string>> outputs;
  for (std::size_t i = 0; i < plan.units.size(); ++i) {
    const PlanUnit& u = plan.units[i];
    const std::string where = concat(source, ": unit ", u.id.empty() ? std::to_string(i) : u.id);
    checkUnitShape(u, where);
    if (!at.emplace(u.id, i).second) fail(source, ": two units have the id ", u.id);
    if (!sessionNames.count(u.session)) fail(where, ": unknown session '", u.session, "'");
    if (std::find(plan.stages.begin(), plan.stages.end(), u.stage) == plan.stages.end())
      fail(where, ": unknown stage '", u.stage, "'");
    if (!outputs.insert({u.session, u.output}).second)
      fail(where, ": another unit writes ", u.output);
  }
  std::set<std::pair<std::string, std::string>> captured;
  for (const auto& u : plan.units)
    for (const auto& in : u.inputs)
      if (!in.sha256.empty()) captured.insert({u.session, in.path});
  for (const auto& u : plan.units) {
    if (captured.count({u.session, u.output}))
      fail(source, ": unit ", u.id, " would write ", u.output, ", which units read as an input");
    for (const auto& dep : u.after)
      if (!at.count(dep)) fail(source, ": unit ", u.id, " waits for unknown unit ", dep);
    for (const auto& in : u.inputs)
      if (!in.from.empty()) {
        if (std::find(u.after.begin(), u.after.end(), in.from) == u.after.end())
          fail(source, ": unit ", u.id, " reads ", in.path, " from ", in.from,
               " without waiting for it");
        const PlanUnit& producer = plan.units[at.at(in.from)];
        if (producer.output != in.path || producer.session != u.session)
          fail(source, ": unit ", u.id, " reads ", in.path, " but ", in.from, " writes ",
               producer.output);
      }
  }
  refuseCycles(plan.units, at, source);
  auto stageIndex = [&](const std::string& s) {
    return std::find(plan.stages.begin(), plan.stages.end(), s) - plan.stages.begin();
  };
  for (const auto& u : plan.units)
    for (const auto& dep : u.after)
      if (stageIndex(plan.units[at.at(dep)].stage) >= stageIndex(u.stage))
        fail(source, ": unit ", u.id, " waits for ", dep,
             ", which is not in an earlier stage (each stage runs as one job array)");
}

nlohmann::json Plan::toJson() const {
  nlohmann::json s = nlohmann::json::array();
  for (const auto& x : sessions)
    s.push_back({{"name", x.name},
                 {"path", x.path.string()},
                 {"kind", x.kind},
                 {"info_sha256", x.infoSha256}});
  nlohmann::json u = nlohmann::json::array();
  for (const auto& x : units) {
    nlohmann::json inputs = nlohmann::json::array();
    for (const auto& in : x.inputs)
      inputs.push_back(in.from.empty() ? nlohmann::json{{"path", in.path}, {"sha256", in.sha256}}
                                       : nlohmann::json{{"path", in.path}, {"from", in.from}});
    u.push_back({{"id", x.id},
                 {"stage", x.stage},
                 {"session", x.session},
                 {"args", x.args},
                 {"inputs", inputs},
                 {"output", x.output},
                 {"after", x.after},
                 {"pixels", x.pixels}});
  }
  return {{"format", "skinstudio-batch-plan"},
          {"version", kPlanVersion},
          {"software_version", SKIN_VERSION},
          {"steps", steps},
          {"render_lights", renderLights},
          {"stages", stages},
          {"sessions", s},
          {"units", u}};
}

Plan Plan::fromJson(const nlohmann::json& j, const std::string& source) {
  Plan p = interpretJson(source, [&] {
    if (j.value("format", "") != "skinstudio-batch-plan")
      fail(source, ": not a skinstudio batch plan (format is not skinstudio-batch-plan)");
    if (j.at("version") != kPlanVersion)
      fail(source, ": plan version ", j.at("version").dump(), " is not supported (this reads ",
           kPlanVersion, ")");
    if (j.at("units").size() > kMaxPlanUnits) fail(source, ": more than ", kMaxPlanUnits, " units");
    Plan out;
    out.steps = j.at("steps").get<std::vector<std::string>>();
    out.renderLights = j.at("render_lights").get<std::vector<std::string>>();
    out.stages = j.at("stages").get<std::vector<std::string>>();
    for (const auto& s : j.at("sessions"))
      out.sessions.push_back({s.at("name").get<std::string>(), s.at("path").get<std::string>(),
                              s.at("kind").get<std::string>(),
                              s.at("info_sha256").get<std::string>()});
    for (const auto& x : j.at("units")) {
      PlanUnit u;
      u.id = x.at("id").get<std::string>();
      u.stage = x.at("stage").get<std::string>();
      u.session = x.at("session").get<std::string>();
      if (x.at("args").size() > kMaxUnitArgs || x.at("inputs").size() > kMaxUnitInputs ||
          x.at("after").size() > kMaxUnitAfter)
        fail(source, ": unit ", u.id, ": too many args, inputs or dependencies");
      u.args = x.at("args").get<std::vector<std::string>>();
      for (const auto& in : x.at("inputs"))
        u.inputs.push_back(
            {in.at("path").get<std::string>(), in.value("sha256", ""), in.value("from", "")});
      u.output = x.at("output").get<std::string>();
      u.after = x.at("after").get<std::vector<std::string>>();
      u.pixels = jsonInteger<std::int64_t>(x.at("pixels"), "pixels", 0);
      out.units.push_back(std::move(u));
    }
    return out;
  });
  checkPlan(p, source);
  return p;
}

Plan Plan::load(const fs::path& path) {
  return fromJson(readJsonFile(path), path.string());
}

void Plan::save(const fs::path& path) const {
  writeFileAtomic(path, jsonText(toJson(), 1) + "\n");
}

const PlanUnit& Plan::unit(const std::string& id) const {
  for (const auto& u : units)
    if (u.id == id) return u;
  fail("the plan has no unit '", id, "'");
}

const PlanSession& Plan::session(const std::string& name) const {
  for (const auto& s : sessions)
    if (s.name == name) return s;
  fail("the plan has no session '", name, "'");
}

void PlanOptions::check() const {
  if (sessions.empty()) fail("batch plan: give at least one session folder");
  if (steps.empty()) fail("--steps: give at least one of fit, render");
  for (const auto& s : steps)
    if (s != "fit" && s != "render")
      fail("--steps: '", s,
           "' is not a step (fit, render; face builds come with the multi-view "
           "workflow)");
  if (std::find(steps.begin(), steps.end(), "render") != steps.end()) {
    if (std::find(steps.begin(), steps.end(), "fit") == steps.end())
      fail("--steps: render needs fit (it renders the fitted maps)");
    if (renderLights.empty()) fail("--render-lights: give at least one light");
    for (const auto& l : renderLights) {
      if (l.find('/') != std::string::npos || !safeId(l))
        fail("--render-lights: '", l, "' must be a light's name (W27, D65, ...), not a file");
      try {
        (void)resolveLight(l, RigProfile{}, WavelengthGrid{});
      } catch (const Error& e) {
        fail("--render-lights: ", e.what());
      }
    }
  }
}

}  // namespace skin::batch
