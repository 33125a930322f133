#pragma once
// What a shot knows about itself, so that a fit decodes it as it was taken: the white level, the
// input encoding and the rig profile (with its γ), from the simulator's manifest.json beside it,
// the capture session's session.json above it, or its own `skinstudio:metadata` header — and how
// a fit settles each of them between the caller's choice, that metadata and the defaults, naming
// where every value came from (docs/formats.md, "Shot metadata").
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "core/io/image_io.h"
#include "core/rig/rig_profile.h"

namespace skin::workflows {

// How a capture's shots decode for a fit: a simulation manifest's `fit`, a capture session's
// `fit_hint`, a shot header's `fit`.
struct FitHint {
  InputEncoding encoding = InputEncoding::Linear;
  double whiteLevel = 1.0;
  bool fittable = true;  // false: the shots need more than the fit undoes (`why`)
  std::string why;
};

// The one reader of fit hints (fit, batch plans). Throws skin::Error naming `source`, the key and
// the value: not an object, input_encoding missing or not linear|srgb|camera, white_level missing
// or not a positive finite number, fittable not a boolean.
FitHint parseFitHint(const nlohmann::json& hint, const std::string& source);

// A setting and where it came from: "manifest DIR/manifest.json", "session DIR/session.json",
// "header DIR/shot.exr" (the path as the shot's was given), or what the caller says
// ("command line", "default").
template <class T>
struct Sourced {
  T value{};
  std::string source;
};

struct ShotMetadata {
  std::optional<Sourced<double>> whiteLevel;
  std::optional<Sourced<InputEncoding>> encoding;
  std::optional<Sourced<RigProfile>> rig;  // its γ decodes `camera` encoding
  // What the metadata says against fitting the shots as they are (a simulated white balance the
  // fit does not undo); the fit goes on and says it.
  std::vector<std::string> notes;
  bool empty() const { return !whiteLevel && !encoding && !rig; }
};

// The metadata of the shot at `shot`, by the first that applies:
// - the simulator's manifest.json in the shot's folder, when it lists the shot's file name
//   (`fit` for the white level and encoding, `scene.rig` for the rig; a `response` whose γ is not
//   the rig's, with a neutral white balance, decodes with the simulated camera's γ);
// - a capture session's session.json in the shot's folder or the one above it (session/camera/
//   shot): `fit_hint` when it has one, and `rig_profile.profile`;
// nothing when neither is there (a plain photograph). Each file is read bounded (json_io); one
// that is there but malformed is a skin::Error naming the file and the key.
ShotMetadata readShotMetadata(const std::filesystem::path& shot);

// The white level and encoding a shot's own header records: a `skinstudio:metadata` attribute
// whose JSON has a `fit` hint (`shot` names the file in the source and in errors). Nothing when
// the header has no such attribute or it is another kind of skinstudio metadata.
ShotMetadata headerShotMetadata(const Image& image, const std::filesystem::path& shot);

// A setting the caller chose that the shots' metadata contradicts: used as chosen, and said.
struct SettingConflict {
  std::string option;    // as the CLI spells it: "white-level", "input-encoding", "rig"
  std::string chosen;    // the chosen value, as text
  std::string metadata;  // the metadata's value, as text
  std::string source;    // where the metadata's value came from
  // "white-level 1 contradicts manifest.json's 0.8 (manifest sim1/manifest.json); 1 is used",
  // the option prefixed by `optionPrefix` ("--" for the command line).
  std::string message(const std::string& optionPrefix = "") const;
};

}  // namespace skin::workflows
