// skinstudio capture session | verify | resume | preset: the paper's two-light protocol on every
// camera of the rig into a session folder that loses nothing (docs/formats.md "Capture session").
#include <iostream>
#include <sstream>

#include "app/cli/command.h"
#include "app/cli/progress.h"
#include "app/cli/rig_args.h"
#include "core/util/error.h"
#include "core/util/json_io.h"
#include "hardware/capture/capture_session.h"

namespace skin::cli {
namespace {

using capture::CapturePreset;
namespace session = capture::session;

const Option kEmulateCount{"emulate-count", "N",
                           "cameras of the built-in emulated rig (--emulated, or when no camera is "
                           "found)",
                           std::to_string(capture::RigConnectionOptions{}.builtInCount)};
const Option kEmulateSize{"emulate-size", "WxH", "the built-in emulated rig's frame size",
                          "600x400"};

void logLine(const std::string& m) {
  std::cerr << "skinstudio: " << m << "\n";
}

// Runs `work` with the rig and the lights open, a progress bar and Ctrl-C as cancel.
template <class Work>
capture::SessionResult withRig(const Args& a, const RigProfile& rig, Work work) {
  capture::RigConnection connection = openRig(a);
  if (connection.ledPort.empty())
    fail("no LED controller: give --led-port (the capture protocol needs the sphere's lights)");
  capture::SphereLights lights(connection.ledPort, rig);
  InterruptGuard guard;
  CliJob job;
  job.ctx.cancel = &guard.token();
  return work(connection, lights, job.ctx);
}

nlohmann::json finish(const capture::SessionResult& r) {
  nlohmann::json j = r.toJson();
  if (r.state == "interrupted")
    throw FailedWithReport(concat(r.dir.string(), ": interrupted at ", r.interruption,
                                  " (the files captured are kept; `skinstudio capture resume ",
                                  r.dir.string(), "` captures the rest)"),
                           j);
  return j;
}

nlohmann::json runSession(const Args& a) {
  const std::filesystem::path dir = a.value("output");
  const CapturePreset preset = CapturePreset::load(a.value("preset"));
  const RigProfile rig = rigProfileOf(a);
  capture::SessionInfo info;
  info.subject = a.get("subject").value_or("");
  info.operatorName = a.get("operator").value_or("");
  info.rigSource = a.get("rig").value_or("built-in default");
  const std::filesystem::path parent = dir.has_parent_path() ? dir.parent_path() : ".";
  for (const auto& p : session::interrupted(parent))
    logLine(concat("note: ", p.string(),
                   " is an interrupted session (`skinstudio capture resume` finishes it)"));
  std::error_code ec;
  if (std::filesystem::exists(dir, ec))
    fail(dir.string(), ": exists (a session never writes into an existing folder)");
  return finish(withRig(a, rig,
                        [&](capture::RigConnection& connection, capture::SphereLights& lights,
                            const JobContext& ctx) {
                          info.fitHint = connection.fitHint;
                          return session::run(dir, preset, info, rig, *connection.rig, lights, ctx,
                                              logLine);
                        }));
}

nlohmann::json runResume(const Args& a) {
  const std::filesystem::path dir = a.positional().at(0);
  if (a.has("close")) return finish(session::close(dir, logLine));
  const RigProfile rig = session::rigProfileOf(dir);
  return finish(withRig(a, rig,
                        [&](capture::RigConnection& connection, capture::SphereLights& lights,
                            const JobContext& ctx) {
                          return session::resume(dir, *connection.rig, lights, ctx, logLine);
                        }));
}

std::string sessionText(const nlohmann::json& r) {
  std::ostringstream o;
  std::size_t files = 0;
  double spread = 0, seconds = 0;
  for (const auto& s : r["steps"]) {
    for (const auto& x : s["exposure"]) {
      ++files;
      if (x.contains("problem"))
        o << "warning: " << x["path"].get<std::string>() << ": " << x["problem"].get<std::string>()
          << "\n";
    }
    spread = std::max(spread, s["spread_s"].get<double>());
    seconds += s["seconds"].get<double>();
  }
  for (const auto& p : r["recovered"]) o << "recovered " << p.get<std::string>() << "\n";
  for (const auto& p : r["removed_partials"])
    o << "removed partial download " << p.get<std::string>() << "\n";
  o << r["session"].get<std::string>() << ": " << r["state"].get<std::string>() << ", "
    << r["steps"].size() << " step(s) captured, " << files << " file(s), trigger spread up to "
    << formatNumber(spread * 1000, 3) << " ms, " << formatNumber(seconds, 3) << " s\n";
  return o.str();
}

nlohmann::json runVerify(const Args& a) {
  const capture::VerifyReport v = session::verify(a.positional().at(0));
  nlohmann::json j = v.toJson();
  if (!v.ok()) {
    int errors = 0;
    std::string first;
    for (const auto& p : v.problems)
      if (p.severity == "error" && errors++ == 0)
        first = (p.path.empty() ? "" : p.path + ": ") + p.message;
    throw FailedWithReport(
        concat(v.dir.string(), ": ", first,
               errors > 1 ? concat(" (and ", errors - 1, " more problem(s))") : std::string()),
        j);
  }
  return j;
}

std::string verifyText(const nlohmann::json& r) {
  std::ostringstream o;
  for (const auto& p : r["problems"])
    o << p["severity"].get<std::string>() << ": " << p["kind"].get<std::string>() << ": "
      << (p.contains("path") ? p["path"].get<std::string>() + ": " : std::string())
      << p["message"].get<std::string>() << "\n";
  o << r["session"].get<std::string>() << ": " << r["state"].get<std::string>() << ", "
    << r["files"].get<int>() << " file(s) checked, " << (r["ok"].get<bool>() ? "ok" : "NOT OK")
    << "\n";
  return o.str();
}

nlohmann::json runPreset(const Args& a) {
  if (a.positional().empty()) return {{"built_in", CapturePreset::builtInNames()}};
  return CapturePreset::load(a.positional().at(0)).toJson();
}

std::string presetText(const nlohmann::json& r) {
  std::ostringstream o;
  if (r.contains("built_in")) {
    for (const auto& n : r["built_in"]) {
      const CapturePreset p = CapturePreset::builtIn(n.get<std::string>());
      o << n.get<std::string>() << ":";
      for (const auto& s : p.steps) o << " " << s.light;
      o << "\n";
    }
    return o.str();
  }
  return jsonText(r, 2) + "\n";
}

}  // namespace

std::vector<Command> captureCommands() {
  const std::vector<Option> rigOptions = {kRig,          kCameraPorts,   kEmulated,
                                          kLedPort,      kCaptureTarget, kCallTimeout,
                                          kEmulateCount, kEmulateSize};
  auto with = [&](std::vector<Option> own) {
    own.insert(own.end(), rigOptions.begin(), rigOptions.end());
    return own;
  };
  std::vector<Command> out;
  out.push_back(
      {{"capture", "session"},
       "run the capture protocol on every camera into a new session folder",
       "",
       "The preset's steps in order (default two-light: the D65 metamer, then the metamer with "
       "the blue LED, paper §4.1), each fired on every camera at once; lights off after the last "
       "step or on any failure; every file downloaded with its SHA-256 into "
       "<camera>/<camera>_<light>_<shot>.<ext>, journaled and checked for clipping and "
       "underexposure. A step that not every camera completed stops the session (exit 1, files "
       "kept); `capture resume` redoes it. Ctrl-C stops cleanly. --emulated uses the built-in "
       "emulated rig; with no camera found it is used too, and said so on stderr.",
       with({{"output", "DIR", "the new session folder", "", 'o'},
             {"preset", "NAME|FILE", "the protocol (see `capture preset`)", "two-light"},
             {"subject", "ID", "the subject's id, recorded in session.json", ""},
             {"operator", "NAME", "the operator (default: the login name)", ""}}),
       0,
       0,
       runSession,
       sessionText});
  out.push_back({{"capture", "verify"},
                 "re-check a session: every file present, checksums, journal complete",
                 "DIR",
                 "Reports each problem (missing, size, checksum, unjournaled, partial, journal, "
                 "step, state as errors; exposure as warnings); exit 1 if there is an error.",
                 {},
                 1,
                 1,
                 runVerify,
                 verifyText});
  out.push_back(
      {{"capture", "resume"},
       "finish an interrupted session, or close it with --close",
       "DIR",
       "Completes the journal first (a torn last line; files renamed into place but not yet "
       "journaled are hashed and recorded; partial downloads are removed), then captures again "
       "from the first step that not every camera completed, with new shot numbers; nothing "
       "already captured is touched. The rig must have the session's cameras (by serial number) "
       "and uses the session's rig profile.",
       with({{"close", "", "close the session as it is, without capturing", ""}}),
       1,
       1,
       runResume,
       sessionText});
  out.push_back({{"capture", "preset"},
                 "list the built-in capture presets, or print one (a starting point for a file)",
                 "[NAME|FILE]",
                 "",
                 {},
                 0,
                 1,
                 runPreset,
                 presetText});
  return out;
}

}  // namespace skin::cli
