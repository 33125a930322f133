// A batch plan and a unit's records as `skinstudio batch` reads them. Built twice
// (tests/fuzz/CMakeLists.txt):
// - fuzz_batch_plan: the input is a plan file (Plan::load). A plan that loads must pass
//   checkPlan again, hold what checkPlan promises (checked here independently: unique ids, known
//   sessions, stages and dependencies, dependencies in earlier stages, the bounds), and
//   round-trip: Plan::fromJson(plan.toJson()).toJson() == plan.toJson().
// - fuzz_batch_record: a fixed one-unit plan over a session folder made once under /tmp; the
//   input is that unit's record (`batch/.units/<output>.json`) or, when its first byte is even
//   (a seed starting with a space or a newline), its failure record (`….failed.json`).
//   unitDiskState must not throw, must say Done only when the record describes the files on disk
//   (the plan's command line, the captured inputs' SHA-256, each file's size and either its
//   modification time or its SHA-256), and must not read a state out of a record that is not
//   there.
#include <fcntl.h>
#include <sys/stat.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <set>

#include "core/util/json_io.h"
#include "core/util/sha256.h"
#include "hardware/batch/batch_plan.h"
#include "hardware/batch/batch_unit.h"
#include "tests/fuzz/fuzz_support.h"

namespace {

namespace fs = std::filesystem;
using skin::batch::Plan;
using skin::batch::PlanUnit;

[[noreturn]] void violated(const char* what, const std::string& detail = {}) {
  std::fprintf(stderr, "fuzz_batch: invariant violated: %s %s\n", what, detail.c_str());
  std::abort();
}

#ifndef SKIN_FUZZ_RECORD

// What checkPlan promises, checked without it.
void checkShape(const Plan& plan) {
  using namespace skin::batch;
  if (plan.units.size() > kMaxPlanUnits) violated("more units than kMaxPlanUnits");
  std::set<std::string> sessions;
  for (const auto& s : plan.sessions) {
    if (!sessions.insert(s.name).second) violated("two sessions named", s.name);
    if (!s.path.is_absolute()) violated("a relative session path", s.path.string());
  }
  std::map<std::string, const PlanUnit*> byId;
  for (const auto& u : plan.units) {
    if (!byId.emplace(u.id, &u).second) violated("two units with the id", u.id);
    if (!sessions.count(u.session)) violated("unknown session", u.session);
    if (&plan.unit(u.id) != &u) violated("Plan::unit finds another unit", u.id);
    if (plan.session(u.session).name != u.session) violated("Plan::session", u.session);
    if (u.args.empty() || u.args.size() > kMaxUnitArgs || u.inputs.size() > kMaxUnitInputs ||
        u.after.size() > kMaxUnitAfter)
      violated("a unit's lists are out of bounds", u.id);
    if (std::count(u.args.begin(), u.args.end(), kOutputPlaceholder) != 1)
      violated("{output} does not appear exactly once in args", u.id);
    const fs::path out(u.output);
    if (out.is_absolute() || out.empty() || out.begin()->string() != kOutputFolder)
      violated("an output outside the batch folder", u.output);
    if (u.pixels < 0) violated("negative pixels", u.id);
  }
  auto stageIndex = [&](const std::string& s) {
    const auto it = std::find(plan.stages.begin(), plan.stages.end(), s);
    if (it == plan.stages.end()) violated("unknown stage", s);
    return it - plan.stages.begin();
  };
  for (const auto& u : plan.units) {
    for (const auto& dep : u.after) {
      const auto it = byId.find(dep);
      if (it == byId.end()) violated("waits for an unknown unit", dep);
      // Every dependency in an earlier stage also rules out cycles.
      if (stageIndex(it->second->stage) >= stageIndex(u.stage))
        violated("a dependency not in an earlier stage", u.id + " -> " + dep);
    }
    for (const auto& in : u.inputs) {
      if (in.sha256.empty() == in.from.empty()) violated("an input with both or neither", u.id);
      if (!in.from.empty() && std::find(u.after.begin(), u.after.end(), in.from) == u.after.end())
        violated("reads from a unit it does not wait for", u.id);
    }
  }
}

void checkLoaded(const Plan& plan) {
  try {
    skin::batch::checkPlan(plan, "loaded");
  } catch (const skin::Error& e) {
    violated("checkPlan refuses a loaded plan:", e.what());
  }
  checkShape(plan);
  const nlohmann::json j = plan.toJson();
  try {
    const Plan again = Plan::fromJson(j, "round trip");
    if (again.toJson() != j) violated("the plan does not round-trip", j.dump());
    // Through the text a saved plan is, too.
    const Plan reread =
        Plan::fromJson(skin::parseJson(skin::jsonText(j, 1), "round trip text"), "round trip text");
    if (reread.toJson() != j) violated("the plan's text does not round-trip", j.dump());
  } catch (const skin::Error& e) {
    violated("the plan's own JSON does not load:", e.what());
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const fs::path p = skin::fuzz::writeScratch("plan.json", skin::fuzz::asText(data, size));
  Plan plan;
  try {
    plan = Plan::load(p);
  } catch (const skin::Error&) {
    return 0;  // refused
  }
  checkLoaded(plan);
  return 0;
}

#else  // SKIN_FUZZ_RECORD

// The fixture: a session folder with two captured inputs and the unit's output, all with a
// fixed modification time so that a seed record can match them.
constexpr std::string_view kBroadband = "broadband";
constexpr std::string_view kBlueMix = "blue-mix";
constexpr std::string_view kOutput = "maps";
constexpr std::int64_t kMtimeNs = 1797930707507278283;

void writeFile(const fs::path& p, std::string_view bytes) {
  fs::create_directories(p.parent_path());
  std::FILE* f = std::fopen(p.c_str(), "wb");
  if (!f || std::fwrite(bytes.data(), 1, bytes.size(), f) != bytes.size() || std::fclose(f) != 0)
    std::abort();
  const timespec t{static_cast<time_t>(kMtimeNs / 1000000000), kMtimeNs % 1000000000};
  const timespec times[2] = {t, t};
  if (::utimensat(AT_FDCWD, p.c_str(), times, 0) != 0) std::abort();
}

struct Fixture {
  fs::path session;
  Plan plan;
  std::string outputSha;

  Fixture() {
    std::string pattern = (fs::temp_directory_path() / "skin-fuzz-record-XXXXXX").string();
    if (::mkdtemp(pattern.data()) == nullptr) std::abort();
    session = fs::path(pattern) / "s1";
    writeFile(session / "broadband.exr", kBroadband);
    writeFile(session / "blue-mix.exr", kBlueMix);
    writeFile(session / "batch/maps-sim.exr", kOutput);
    outputSha = skin::sha256Hex(kOutput);
    const nlohmann::json unit = {
        {"id", "s1/fit/sim"},
        {"stage", "fit"},
        {"session", "s1"},
        {"args",
         {"fit", "--broadband", "broadband.exr", "--blue-mix", "blue-mix.exr", "--input-encoding",
          "linear", "--white-level", "0.8", "-o", "{output}"}},
        {"inputs",
         {{{"path", "broadband.exr"}, {"sha256", skin::sha256Hex(kBroadband)}},
          {{"path", "blue-mix.exr"}, {"sha256", skin::sha256Hex(kBlueMix)}}}},
        {"output", "batch/maps-sim.exr"},
        {"after", nlohmann::json::array()},
        {"pixels", 1024}};
    const nlohmann::json j = {{"format", "skinstudio-batch-plan"},
                              {"version", skin::batch::kPlanVersion},
                              {"steps", {"fit"}},
                              {"render_lights", nlohmann::json::array()},
                              {"stages", {"fit"}},
                              {"sessions",
                               {{{"name", "s1"},
                                 {"path", session.string()},
                                 {"kind", "simulation"},
                                 {"info_sha256", ""}}}},
                              {"units", {unit}}};
    plan = Plan::fromJson(j, "fixture");  // a skin::Error here is the harness's own fault
  }
  ~Fixture() {
    std::error_code ec;
    fs::remove_all(session.parent_path(), ec);
  }
};

const Fixture& fixture() {
  static const Fixture f;
  return f;
}

// A recorded file's facts match the file: its size and either its time or its hash.
bool matches(const fs::path& p, const nlohmann::json& r) {
  struct stat st {};
  if (::stat(p.c_str(), &st) != 0) violated("a fixture file is gone", p.string());
  const std::int64_t mtime =
      static_cast<std::int64_t>(st.st_mtim.tv_sec) * 1000000000 + st.st_mtim.tv_nsec;
  try {
    if (r.value("bytes", std::uintmax_t{0}) != static_cast<std::uintmax_t>(st.st_size))
      return false;
    if (r.value("mtime_ns", std::int64_t{0}) == mtime) return true;
    return r.value("sha256", "") == skin::sha256File(p);
  } catch (const nlohmann::json::exception&) {
    return false;
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const Fixture& fx = fixture();
  const PlanUnit& u = fx.plan.units.front();
  const fs::path recordPath = skin::batch::unitRecordPath(fx.plan, u);
  const fs::path failurePath = skin::batch::unitFailurePath(fx.plan, u);
  const bool asFailure = size > 0 && data[0] % 2 == 0;
  std::error_code ec;
  fs::remove(recordPath, ec);
  fs::remove(failurePath, ec);
  fs::create_directories(recordPath.parent_path());
  {
    std::FILE* f = std::fopen((asFailure ? failurePath : recordPath).c_str(), "wb");
    if (!f || std::fwrite(data, 1, size, f) != size || std::fclose(f) != 0) std::abort();
  }

  skin::batch::UnitDiskState s;
  try {
    s = skin::batch::unitDiskState(fx.plan, u);
  } catch (const std::exception& e) {
    violated("unitDiskState threw:", e.what());
  } catch (...) {
    violated("unitDiskState threw something else");
  }

  if (asFailure) {
    if (s.state != skin::batch::UnitState::Failed && s.state != skin::batch::UnitState::Ready)
      violated("a state other than failed or ready without a record:",
               skin::batch::unitStateName(s.state));
  } else {
    if (s.state == skin::batch::UnitState::Failed || s.attempts != 0)
      violated("failed without a failure record");
  }
  if (s.state == skin::batch::UnitState::Ready && s.attempts != 0)
    violated("ready with failed attempts");
  if (s.state != skin::batch::UnitState::Done) return 0;

  // Done: the record must describe the plan's unit and the files as they are.
  nlohmann::json r;
  try {
    r = skin::parseJson(skin::fuzz::asText(data, size), "record");
  } catch (const skin::Error& e) {
    violated("done from a record that does not parse:", e.what());
  }
  if (r.value("args", nlohmann::json()) != nlohmann::json(u.args))
    violated("done with another command line");
  const fs::path dir = fx.plan.sessionPath(u);
  for (const auto& in : u.inputs) {
    const nlohmann::json& ri = r.at("inputs").at(in.path);
    if (ri.value("sha256", "") != in.sha256) violated("done with another input hash", in.path);
    if (!matches(dir / in.path, ri)) violated("done with an input that changed", in.path);
  }
  const nlohmann::json& ro = r.at("output");
  if (!matches(dir / u.output, ro)) violated("done with an output that changed");
  if (s.sha256 != ro.value("sha256", "")) violated("done: the state's hash is not the record's");
  // The size and time are trusted as make and rsync trust them; a record that also has the
  // real hash is the only one checkUnitInputs accepts for a dependent unit.
  if (ro.value("mtime_ns", std::int64_t{0}) != kMtimeNs && s.sha256 != fx.outputSha)
    violated("done with the wrong output hash", s.sha256);
  return 0;
}

#endif  // SKIN_FUZZ_RECORD
