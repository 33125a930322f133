// makePlan: what a batch does with each session folder. A capture session gives one fit per
// camera (its complete broadband and blue-mix pair, decoded as its fit hint says); a simulation
// folder gives one fit of its pair (decoded as its manifest says). Each fit is rendered under
// each of the plan's lights.
#include <algorithm>
#include <set>

#include "core/io/image_io.h"
#include "core/rig/rig_profile.h"
#include "core/util/atomic_file.h"
#include "core/util/json_io.h"
#include "core/util/sha256.h"
#include "core/workflows/shot_metadata.h"
#include "hardware/batch/batch_plan.h"
#include "hardware/capture/capture_session.h"

namespace skin::batch {

namespace fs = std::filesystem;

namespace {

struct View {
  std::string name;  // the camera's name, or "sim"
  fs::path broadband, blueMix;
};

// What every fit of a session shares: how its shots decode, and the rig profile file when the
// session's is not the shipped one.
struct SessionFit {
  std::vector<View> views;
  std::string encoding = "linear";
  double whiteLevel = 1.0;
  std::string rigFile;  // relative to the session; empty: the shipped profile
};

std::string nameOf(const fs::path& dir) {
  std::string out;
  for (char c : dir.filename().string())
    out +=
        std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_' || c == '-' ? c : '_';
  return out;
}

SessionFit captureSessionFit(const fs::path& dir) {
  SessionFit f;
  for (const auto& p : capture::session::viewPairs(dir))
    f.views.push_back({p.camera, fs::relative(p.broadband, dir), fs::relative(p.blueMix, dir)});
  const nlohmann::json info = capture::session::readInfo(dir);
  if (info.contains("fit_hint")) {
    const workflows::FitHint hint =
        workflows::parseFitHint(info["fit_hint"], (dir / "session.json").string() + ": fit_hint");
    f.encoding = std::string(inputEncodingName(hint.encoding));
    f.whiteLevel = hint.whiteLevel;
  }
  const RigProfile rig = capture::session::rigProfileOf(dir);
  if (rig.hash() != RigProfile{}.hash()) {
    // The fit must decode with the rig the session was lit and calibrated with: a copy beside
    // the outputs, written once (the same bytes every time the plan is made).
    const fs::path file = dir / kOutputFolder / ("rig-" + rig.hash().substr(0, 12) + ".json");
    fs::create_directories(file.parent_path());
    if (!fs::exists(file)) rig.save(file);
    f.rigFile = fs::relative(file, dir).string();
  }
  return f;
}

SessionFit simulationFit(const fs::path& dir) {
  const fs::path manifest = dir / "manifest.json";
  const nlohmann::json m = readJsonFile(manifest);
  SessionFit f;
  interpretJson(manifest.string(), [&] {
    if (m.value("format", "") != "skinstudio-simulation")
      fail(manifest.string(), ": not a skinstudio simulation manifest");
    const workflows::FitHint fit =
        workflows::parseFitHint(m.at("fit"), manifest.string() + ": fit");
    if (!fit.fittable)
      fail(dir.string(), ": this simulation cannot be fitted as it is (",
           fit.why.empty() ? std::string("see its manifest") : fit.why, ")");
    f.encoding = std::string(inputEncodingName(fit.encoding));
    f.whiteLevel = fit.whiteLevel;
    if (m.at("rig_sha256").get<std::string>() != RigProfile{}.hash())
      fail(dir.string(),
           ": simulated with a rig profile other than the shipped one; fit it with "
           "`skinstudio fit --rig` instead");
    View v{"sim", {}, {}};
    for (const auto& file : m.at("files")) {
      const std::string shot = file.at("shot").get<std::string>();
      if (shot == "broadband") v.broadband = file.at("file").get<std::string>();
      if (shot == "blue-mix") v.blueMix = file.at("file").get<std::string>();
    }
    if (v.broadband.empty() || v.blueMix.empty())
      fail(manifest.string(), ": the simulation has no broadband and blue-mix pair to fit");
    f.views.push_back(v);
  });
  return f;
}

PlanSession readSession(const fs::path& given, SessionFit& fit) {
  std::error_code ec;
  if (!fs::is_directory(given, ec)) fail(given.string(), ": no such session folder");
  const fs::path dir = fs::canonical(given);
  PlanSession s{nameOf(dir), dir, "", ""};
  if (fs::is_regular_file(dir / "session.json", ec)) {
    s.kind = "capture";
    s.infoSha256 = sha256File(dir / "session.json");
    fit = captureSessionFit(dir);
  } else if (fs::is_regular_file(dir / "manifest.json", ec)) {
    s.kind = "simulation";
    s.infoSha256 = sha256File(dir / "manifest.json");
    fit = simulationFit(dir);
  } else {
    fail(given.string(),
         ": not a capture session (no session.json) or a simulation folder (no "
         "manifest.json)");
  }
  return s;
}

void addUnits(Plan& plan, const PlanSession& s, const SessionFit& fit, const JobContext& ctx) {
  const bool render = std::find(plan.steps.begin(), plan.steps.end(), "render") != plan.steps.end();
  for (const View& v : fit.views) {
    if (ctx.cancelled()) throw Cancelled();
    PlanUnit u;
    u.id = s.name + "/fit/" + v.name;
    u.stage = "fit";
    u.session = s.name;
    u.output = std::string(kOutputFolder) + "/maps-" + v.name + ".exr";
    u.args = {"fit",        "--broadband",      v.broadband.string(),
              "--blue-mix", v.blueMix.string(), "--input-encoding",
              fit.encoding, "--white-level",    nlohmann::json(fit.whiteLevel).dump()};
    u.inputs = {{v.broadband.string(), sha256File(s.path / v.broadband), ""},
                {v.blueMix.string(), sha256File(s.path / v.blueMix), ""}};
    if (!fit.rigFile.empty()) {
      u.args.insert(u.args.end(), {"--rig", fit.rigFile});
      u.inputs.push_back({fit.rigFile, sha256File(s.path / fit.rigFile), ""});
    }
    u.args.insert(u.args.end(), {"-o", kOutputPlaceholder});
    const auto [w, h] = readImageSize(s.path / v.broadband);
    u.pixels = static_cast<std::int64_t>(w) * h;
    plan.units.push_back(u);
    if (!render) continue;
    for (const auto& light : plan.renderLights) {
      PlanUnit r;
      r.id = s.name + "/render/" + v.name + "/" + light;
      r.stage = "render";
      r.session = s.name;
      r.output = std::string(kOutputFolder) + "/render-" + v.name + "-" + light + ".png";
      r.args = {"render", u.output, "--illuminant", light};
      if (!fit.rigFile.empty()) r.args.insert(r.args.end(), {"--rig", fit.rigFile});
      r.args.insert(r.args.end(), {"-o", kOutputPlaceholder});
      r.inputs = {{u.output, "", u.id}};
      if (!fit.rigFile.empty())
        r.inputs.push_back({fit.rigFile, sha256File(s.path / fit.rigFile), ""});
      r.after = {u.id};
      r.pixels = u.pixels;
      plan.units.push_back(r);
    }
  }
}

}  // namespace

Plan makePlan(const PlanOptions& o, const JobContext& ctx) {
  o.check();
  Plan plan;
  plan.steps = o.steps;
  plan.renderLights = o.renderLights;
  for (const char* stage : {"fit", "render"})
    if (std::find(o.steps.begin(), o.steps.end(), stage) != o.steps.end())
      plan.stages.push_back(stage);
  std::set<std::string> names;
  for (std::size_t i = 0; i < o.sessions.size(); ++i) {
    SessionFit fit;
    PlanSession s = readSession(o.sessions[i], fit);
    if (!names.insert(s.name).second)
      fail(o.sessions[i].string(), ": another session of the plan has the folder name ", s.name,
           " (outputs and unit ids are named after it)");
    addUnits(plan, s, fit, ctx);
    plan.sessions.push_back(std::move(s));
    ctx.report(static_cast<double>(i + 1) / static_cast<double>(o.sessions.size()));
  }
  checkPlan(plan, "batch plan");
  return plan;
}

}  // namespace skin::batch
