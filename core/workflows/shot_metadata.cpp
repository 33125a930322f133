#include "core/workflows/shot_metadata.h"

#include <cmath>

#include "core/util/error.h"
#include "core/util/json_io.h"

namespace skin::workflows {

namespace fs = std::filesystem;

namespace {

// "<kind> PATH" for a file the metadata came from, the path as the shot's was given (a batch
// unit's relative paths keep its bundle's bytes the same wherever the session lies).
std::string sourceOf(const char* kind, const fs::path& file) {
  return std::string(kind) + " " + file.lexically_normal().string();
}

bool isFile(const fs::path& p) {
  std::error_code ec;
  return fs::is_regular_file(p, ec);
}

void applyHint(ShotMetadata& m, const FitHint& hint, const std::string& source) {
  m.whiteLevel = Sourced<double>{hint.whiteLevel, source};
  m.encoding = Sourced<InputEncoding>{hint.encoding, source};
}

// The simulator's manifest: its fit hint, and the rig the scene was rendered with. A response γ
// other than the rig's decodes with the simulated camera's (the fit decodes `camera` encoding
// with the rig's γ); a white balance the fit does not undo is a note.
ShotMetadata fromManifest(const fs::path& file, const nlohmann::json& m) {
  ShotMetadata out;
  const std::string source = sourceOf("manifest", file);
  interpretJson(file.string(), [&] {
    const FitHint hint = parseFitHint(m.at("fit"), file.string() + ": fit");
    applyHint(out, hint, source);
    const nlohmann::json& scene = m.at("scene");
    RigProfile rig = RigProfile::fromJson(scene.at("rig"), file.string() + ": scene.rig");
    if (hint.encoding == InputEncoding::Camera) {
      const auto& camera = scene.at("camera");
      const auto gamma = camera.at("gamma").get<std::vector<double>>();
      const auto balance = camera.at("white_balance").get<std::vector<double>>();
      if (gamma.size() != 3 || balance.size() != 3)
        fail(file.string(), ": scene.camera.gamma and white_balance must hold three numbers");
      const bool neutral = balance[0] == 1 && balance[1] == 1 && balance[2] == 1;
      if (!neutral)
        out.notes.push_back(
            concat(file.string(), ": ",
                   hint.why.empty() ? "the simulated white balance is not undone" : hint.why));
      for (int c = 0; c < 3; ++c) {
        const double g = gamma[static_cast<std::size_t>(c)];
        if (!(g > 0) || !std::isfinite(g))
          fail(file.string(), ": scene.camera.gamma[", c, "] = ", g, " is not positive");
        rig.gamma[c] = g;  // the γ the shots were encoded with
      }
    } else if (!hint.fittable) {
      out.notes.push_back(concat(file.string(), ": ", hint.why));
    }
    out.rig = Sourced<RigProfile>{std::move(rig), source};
  });
  return out;
}

// A capture session's session.json: its fit hint (the emulated rig's) and its rig profile.
ShotMetadata fromSession(const fs::path& file, const nlohmann::json& info) {
  ShotMetadata out;
  const std::string source = sourceOf("session", file);
  interpretJson(file.string(), [&] {
    if (info.contains("fit_hint"))
      applyHint(out, parseFitHint(info.at("fit_hint"), file.string() + ": fit_hint"), source);
    if (info.contains("rig_profile"))
      out.rig = Sourced<RigProfile>{RigProfile::fromJson(info.at("rig_profile").at("profile"),
                                                         file.string() + ": rig_profile.profile"),
                                    source};
  });
  return out;
}

// Whether a simulation manifest lists the shot's file among its files.
bool manifestLists(const fs::path& file, const nlohmann::json& m, const std::string& name) {
  return interpretJson(file.string(), [&] {
    for (const auto& f : m.at("files"))
      if (f.at("file").get<std::string>() == name) return true;
    return false;
  });
}

}  // namespace

FitHint parseFitHint(const nlohmann::json& hint, const std::string& source) {
  if (!hint.is_object()) fail(source, ": must be an object, not ", jsonText(hint));
  FitHint h;
  const auto encoding = hint.find("input_encoding");
  if (encoding == hint.end() || !encoding->is_string() ||
      (*encoding != "linear" && *encoding != "srgb" && *encoding != "camera"))
    fail(source, ": key 'input_encoding' = ",
         encoding == hint.end() ? std::string("(missing)") : jsonText(*encoding),
         " is not linear, srgb or camera");
  h.encoding = parseInputEncoding(encoding->get<std::string>());
  const auto white = hint.find("white_level");
  if (white == hint.end() || !white->is_number() || !std::isfinite(white->get<double>()) ||
      !(white->get<double>() > 0))
    fail(source, ": key 'white_level' = ",
         white == hint.end() ? std::string("(missing)") : jsonText(*white),
         " is not a positive number");
  h.whiteLevel = white->get<double>();
  if (const auto f = hint.find("fittable"); f != hint.end()) {
    if (!f->is_boolean()) fail(source, ": key 'fittable' = ", jsonText(*f), " is not a boolean");
    h.fittable = f->get<bool>();
  }
  if (const auto w = hint.find("why"); w != hint.end() && w->is_string()) h.why = *w;
  return h;
}

ShotMetadata readShotMetadata(const fs::path& shot) {
  const fs::path dir = shot.parent_path().empty() ? fs::path(".") : shot.parent_path();
  const fs::path manifest = dir / "manifest.json";
  if (isFile(manifest)) {
    const nlohmann::json m = readJsonFile(manifest);
    const bool simulation = m.is_object() && m.value("format", "") == "skinstudio-simulation";
    if (simulation && manifestLists(manifest, m, shot.filename().string()))
      return fromManifest(manifest, m);
  }
  // session/camera/shot, or a shot directly in the session folder.
  for (const fs::path& folder : {dir.parent_path(), dir}) {
    if (folder.empty()) continue;
    const fs::path info = folder / "session.json";
    if (!isFile(info)) continue;
    const nlohmann::json j = readJsonFile(info);
    if (j.is_object() && j.value("format", "") == "skinstudio-capture-session")
      return fromSession(info, j);
  }
  return {};
}

ShotMetadata headerShotMetadata(const Image& image, const fs::path& shot) {
  const auto it = image.attributes.find("skinstudio:metadata");
  if (it == image.attributes.end()) return {};
  const std::string where = shot.string() + ": skinstudio:metadata";
  const nlohmann::json j = parseJson(it->second, where);
  ShotMetadata out;
  if (j.is_object() && j.contains("fit"))
    applyHint(out, parseFitHint(j.at("fit"), where + " fit"), sourceOf("header", shot));
  return out;
}

std::string SettingConflict::message(const std::string& optionPrefix) const {
  const std::string file = source.substr(source.find_last_of('/') + 1);
  return concat(optionPrefix, option, " ", chosen, " contradicts ", file, "'s ", metadata, " (",
                source, "); ", chosen, " is used");
}

}  // namespace skin::workflows
