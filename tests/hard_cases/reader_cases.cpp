// Hard cases: readers and writers. Every file a user or another program can hand skinstudio, at
// its worst: nested past any stack, larger than memory, of the wrong kind (FIFO, device, link),
// with values of the wrong type or range, or naming paths outside where they belong.
#include <OpenImageIO/imageio.h>
#include <sys/stat.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "core/fit/antera.h"
#include "core/fit/fit.h"
#include "core/io/image_io.h"
#include "core/io/map_bundle.h"
#include "core/lut/lut.h"
#include "core/nn/cascade.h"
#include "core/rig/rig_profile.h"
#include "core/sim/scene.h"
#include "core/skin/model_config.h"
#include "core/spectral/table_io.h"
#include "core/util/atomic_file.h"
#include "core/util/error.h"
#include "core/util/file_read.h"
#include "core/util/json_io.h"
#include "core/util/sha256.h"
#include "hardware/camera/camera_rig.h"
#include "hardware/capture/capture_preset.h"
#include "hardware/capture/capture_session.h"
#include "tests/hard_cases/hard_cases.h"

namespace skin::hard {

namespace fs = std::filesystem;

namespace {

fs::path scratchFile(const std::string& name, const std::string& bytes) {
  const fs::path p = scratchDir() / name;
  fs::create_directories(p.parent_path());
  std::ofstream(p, std::ios::binary | std::ios::trunc) << bytes;
  return p;
}

std::string readBack(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

std::string nested(int depth) {
  return std::string(static_cast<std::size_t>(depth), '[') +
         std::string(static_cast<std::size_t>(depth), ']');
}

// A document whose `key` holds an array nested 100 000 deep (a 200 kB file).
std::string deepUnder(const std::string& key) {
  return "{\"" + key + "\": " + nested(100000) + "}";
}

// A minimal session folder: session.json with the given cameras, and a journal.
fs::path sessionFolder(const std::string& name, const nlohmann::json& cameras,
                       const std::string& journal) {
  const fs::path dir = scratchDir() / name;
  fs::create_directories(dir);
  const nlohmann::json info = {
      {"format", "skinstudio-capture-session"},
      {"version", 1},
      {"preset",
       capture::CapturePreset::builtIn(capture::CapturePreset::builtInNames().front()).toJson()},
      {"cameras", cameras}};
  scratchFile(name + "/session.json", info.dump());
  scratchFile(name + "/journal.jsonl", journal);
  return dir;
}

// Holds when verify reports a problem containing `needle` (verify reports, it does not throw).
Outcome verifyReports(const fs::path& dir, const std::string& needle) {
  const capture::VerifyReport v = capture::session::verify(dir);
  for (const auto& p : v.problems)
    if (p.message.find(needle) != std::string::npos) {
      std::string message = p.message;
      const std::string d = scratchDir().string();
      for (std::size_t at; (at = message.find(d)) != std::string::npos;)
        message.replace(at, d.size(), "DIR");
      return {true, "verify: " + v.state + ": " + message};
    }
  return {false, "verify: " + v.state + ", " + std::to_string(v.problems.size()) + " problems"};
}

std::vector<Case> fileKindCases() {
  return {
      {"whole-file reader", "a FIFO with no writer", "error at once: is a FIFO",
       [] {
         const fs::path fifo = scratchDir() / "pipe";
         ::mkfifo(fifo.c_str(), 0600);
         return errorContaining([&] { readTextFile(fifo); }, {"is a FIFO"});
       }},
      {"whole-file reader", "/dev/zero (endless)", "error at once: a character device",
       [] { return errorContaining([] { readTextFile("/dev/zero"); }, {"character device"}); }},
      {"whole-file reader", "17 bytes where 16 are allowed", "error naming the cap",
       [] {
         const fs::path p = scratchFile("seventeen.txt", std::string(17, 'x'));
         return errorContaining([&] { readTextFile(p, 16); }, {"more than the 16 bytes"});
       }},
      {"atomic writer", "target is a FIFO", "refused; the FIFO stays a FIFO",
       [] {
         const fs::path fifo = scratchDir() / "out-fifo";
         ::mkfifo(fifo.c_str(), 0600);
         Outcome o = errorContaining([&] { writeFileAtomic(fifo, "x"); }, {"not a regular file"});
         o.holds = o.holds && fs::is_fifo(fifo);
         return o;
       }},
      {"atomic writer", "target is a symbolic link to a file", "refused; the linked file unchanged",
       [] {
         const fs::path real = scratchFile("real.txt", "keep");
         const fs::path link = scratchDir() / "link.txt";
         fs::create_symlink(real, link);
         Outcome o = errorContaining([&] { writeFileAtomic(link, "new"); }, {"symbolic link"});
         o.holds = o.holds && readBack(real) == "keep" && fs::is_symlink(link);
         return o;
       }},
      {"atomic writer", "target is a folder", "refused naming the folder",
       [] {
         fs::create_directories(scratchDir() / "a-folder");
         return errorContaining([] { writeFileAtomic(scratchDir() / "a-folder", "x"); },
                                {"is a folder"});
       }},
      {"atomic writer", "empty output path", "refused (not \"(Success)\")",
       [] { return errorContaining([] { writeFileAtomic("", "x"); }, {"output path is empty"}); }},
      {"atomic writer", "a temporary left by a killed run", "removed by the next write beside it",
       [] {
         const fs::path stale = scratchFile(".stale.tmp4194305-7.json", "partial");
         fs::last_write_time(stale, fs::file_time_type::clock::now() - std::chrono::hours(1));
         writeFileAtomic(scratchDir() / "stale.json", "{}");
         return Outcome{!fs::exists(stale) && readBack(scratchDir() / "stale.json") == "{}",
                        fs::exists(stale) ? "stale temporary kept" : "stale temporary removed"};
       }},
      {"atomic folder", "the folder appears while it is being filled", "refused; nothing replaced",
       [] {
         const fs::path dir = scratchDir() / "racing";
         Outcome o = errorContaining(
             [&] {
               createFolderAtomic(dir, "results", [&](const fs::path&) {
                 fs::create_directory(dir);  // another process wins the race
               });
             },
             {"appeared while it was being written"});
         o.holds = o.holds && fs::is_empty(dir);
         return o;
       }},
  };
}

std::vector<Case> jsonCases() {
  return {
      {"JSON reader", "100 000 nested arrays", "error: nested more than 64 levels",
       [] {
         return errorContaining([] { parseJson(nested(100000), "doc"); }, {"nested more than 64"});
       }},
      {"JSON reader", "64 nested arrays", "parsed",
       [] {
         return succeeds([] {
           return "depth " + std::to_string(jsonNestingDepth(parseJson(nested(64), "doc").dump()));
         });
       }},
      {"JSON reader", "brackets inside strings", "not counted as nesting",
       [] { return within(jsonNestingDepth("{\"a\": \"[[[[\\\"[[[\"}"), 1, 1, 3); }},
      {"JSON reader", "the number 1e999", "error naming the number",
       [] {
         return errorContaining([] { parseJson("[1e999]", "doc"); }, {"number overflow", "1e999"});
       }},
      {"JSON reader", "text after the value", "error",
       [] { return errorContaining([] { parseJson("{} {}", "doc"); }, {"doc: not valid JSON"}); }},
      {"JSON integers", "4294967298 for a count of at most 512", "error (not wrapped to 2)",
       [] {
         return errorContaining(
             [] { jsonIntegerIn(nlohmann::json(4294967298ULL), "bins", 2, 512); },
             {"bins = 4294967298 is more than 512"});
       }},
      {"JSON integers", "16.9 for a count", "error (not truncated to 16)",
       [] {
         return errorContaining([] { jsonIntegerIn(nlohmann::json(16.9), "n", 1, 100); },
                                {"not a whole number"});
       }},
      {"JSON writer", "a path that is not UTF-8", "written with U+FFFD",
       [] {
         return succeeds([] { return jsonText(nlohmann::json{{"p", std::string("a\xff")}}); });
       }},
  };
}

std::vector<Case> deepDocumentCases() {
  const auto deep = [](const char* subject, const char* file, const std::string& text,
                       std::function<void(const fs::path&)> load) {
    return Case{subject, "a key nested 100 000 deep", "error naming the file, no crash", [=] {
                  const fs::path p = scratchFile(file, text);
                  return errorContaining([&] { load(p); }, {file, "nested more than 64"});
                }};
  };
  return {
      deep("rig profile", "deep-rig.json", deepUnder("provenance"),
           [](const fs::path& p) { RigProfile::load(p); }),
      deep("model configuration", "deep-config.json", deepUnder("layers"),
           [](const fs::path& p) { SkinModelConfig::load(p); }),
      deep(".skinnn network", "deep.skinnn", deepUnder("training"),
           [](const fs::path& p) { NnCascade::load(p); }),
      deep("scene", "deep-scene.json", deepUnder("rig"), [](const fs::path& p) { Scene::load(p); }),
      deep("capture preset", "deep-preset.json", deepUnder("steps"),
           [](const fs::path& p) { capture::CapturePreset::load(p.string()); }),
      deep("camera names", "deep-cameras.json", deepUnder("names"),
           [](const fs::path& p) { camera::CameraNames::load(p); }),
      {"map-bundle metadata", "metadata nested 100 000 deep", "error naming the file, no crash",
       [] {
         Image img;
         img.width = img.height = 2;
         img.channels = 1;
         img.channelNames = {"Cm"};
         img.pixels.assign(4, 0.f);
         img.attributes["skinstudio:metadata"] = deepUnder("fit");
         const fs::path p = scratchDir() / "deep-maps.exr";
         writeImage(p, img);
         return errorContaining([&] { readMapBundle(p); },
                                {"deep-maps.exr", "nested more than 64"});
       }},
  };
}

std::vector<Case> typeAndRangeCases() {
  const auto scene = [](const char* extreme, const char* file, const std::string& text,
                        const char* key) {
    return Case{"scene", extreme, std::string("error naming ") + key, [=] {
                  const fs::path p = scratchFile(file, text);
                  return errorContaining([&] { Scene::load(p); }, {file, key});
                }};
  };
  return {
      scene("render.lut_bins 4294967298", "bins.json",
            R"({"render": {"lut_bins": [4294967298, 10, 64, 4]}})", "render.lut_bins"),
      scene("subject.size 4294967304", "size.json", R"({"subject": {"size": [4294967304, 8]}})",
            "subject.size[0]"),
      scene("camera.white_balance 1e300", "wb.json",
            R"({"camera": {"white_balance": [1e300, 1, 1]}})", "camera.white_balance"),
      scene("text after the scene object", "two.json", R"({"version": 1} {"version": 2})",
            "not valid JSON"),
      {"rig profile", "\"format\": 1", "error naming the key",
       [] {
         const fs::path p = scratchFile("format-number.json", R"({"format": 1})");
         return errorContaining([&] { RigProfile::load(p); }, {"format-number.json", "format"});
       }},
      {"session.json", "an array instead of an object", "error naming the file",
       [] {
         const fs::path dir = scratchDir() / "array-session";
         scratchFile("array-session/session.json", "[1, 2]");
         scratchFile("array-session/journal.jsonl", "");
         return errorContaining([&] { capture::session::stateOf(dir); },
                                {"session.json", "a session file is a JSON object"});
       }},
      {"camera names file", "a name \"../x\"", "error: not a file-name part",
       [] {
         const fs::path p = scratchFile(
             "cameras.json", R"({"format": "skinstudio-camera-names", "names": {"S1": "../x"}})");
         return errorContaining([&] { camera::CameraNames::load(p); },
                                {"cameras.json", "file-name part"});
       }},
  };
}

std::vector<Case> sessionCases() {
  return {
      {"session.json", "camera name \"../escape\"", "refused; nothing outside the session touched",
       [] {
         const fs::path victim = scratchFile("escape/keep.jpg", "capture");
         const fs::path dir = sessionFolder(
             "escaping", nlohmann::json::array({{{"name", "../escape"}, {"serial", "S1"}}}), "");
         Outcome o = errorContaining([&] { capture::session::close(dir); },
                                     {"not a plain folder name inside the session"});
         o.holds = o.holds && readBack(victim) == "capture";
         return o;
       }},
      {"journal", "a file record at /etc/hostname", "a problem; the file is not read",
       [] {
         const fs::path dir = sessionFolder(
             "absolute", nlohmann::json::array({{{"name", "C1"}, {"serial", "S1"}}}),
             R"({"event":"file","path":"/etc/hostname","bytes":1,"sha256":"x","step":0,"shot":1})"
             "\n");
         return verifyReports(dir, "is not a relative path inside the session");
       }},
      {"journal", "a record whose step is a string", "a problem naming the line and key",
       [] {
         const fs::path dir = sessionFolder(
             "wrong-type", nlohmann::json::array({{{"name", "C1"}, {"serial", "S1"}}}),
             "{\"event\":\"step-begin\",\"step\":\"x\",\"shot\":1}\n");
         return verifyReports(dir, "line 1: (/step) type must be number");
       }},
  };
}

// One PNG chunk: length, type, data and the CRC-32 of type and data (PNG specification §5.3).
std::string pngChunk(const std::string& type, const std::string& data) {
  const auto be32 = [](std::uint32_t v) {
    return std::string{static_cast<char>(v >> 24), static_cast<char>(v >> 16),
                       static_cast<char>(v >> 8), static_cast<char>(v)};
  };
  std::uint32_t crc = 0xFFFFFFFFu;
  for (unsigned char c : type + data) {
    crc ^= c;
    for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
  }
  return be32(static_cast<std::uint32_t>(data.size())) + type + data + be32(~crc);
}

// A 100-byte PNG whose header claims `width` × `height` 8-bit RGB pixels.
std::string pngClaiming(std::uint32_t width, std::uint32_t height) {
  const auto be32 = [](std::uint32_t v) {
    return std::string{static_cast<char>(v >> 24), static_cast<char>(v >> 16),
                       static_cast<char>(v >> 8), static_cast<char>(v)};
  };
  return std::string("\x89PNG\r\n\x1a\n", 8) +
         pngChunk("IHDR", be32(width) + be32(height) + std::string("\x08\x02\x00\x00\x00", 5)) +
         pngChunk("IDAT", std::string("\x78\x9c\x03\x00", 4)) + pngChunk("IEND", "");
}

std::vector<Case> imageCases() {
  return {
      {"image reader", "a PNG header claiming 100000 × 100000", "error before allocating",
       [] {
         const fs::path p = scratchFile("huge.png", pngClaiming(100000, 100000));
         return errorContaining([&] { readImage(p); }, {"huge.png", "more than the"});
       }},
      {"image reader", "an EXR whose data window is wider than its display window", "error",
       [] {
         const fs::path p = scratchDir() / "window.exr";
         OIIO::ImageSpec spec(8, 4, 1, OIIO::TypeFloat);
         spec.full_width = 4;  // the display window: 4 × 4
         auto out = OIIO::ImageOutput::create(p.string());
         const std::vector<float> pixels(32, 0.5f);
         out->open(p.string(), spec);
         out->write_image(OIIO::TypeFloat, pixels.data());
         out->close();
         return errorContaining([&] { readImage(p); }, {"window.exr", "is not the display window"});
       }},
      {"image writer", "seven channels into a PNG", "error; no temporary file left",
       [] {
         Image img;
         img.width = img.height = 2;
         img.channels = 7;
         img.pixels.assign(28, 0.f);
         const fs::path dir = scratchDir() / "png7";
         fs::create_directories(dir);
         Outcome o = errorContaining([&] { writeImage(dir / "x.png", img); }, {"x.png"});
         o.holds = o.holds && fs::is_empty(dir);
         return o;
       }},
  };
}

// The kd-tree kept beside a LUT (fit's search cache) with its header line replaced by `header`.
Outcome damagedSearchCache(const std::string& header) {
  const fs::path dir = scratchDir() / ("kdtree-" + sha256Hex(header).substr(0, 8));
  fs::create_directories(dir);
  LutBuildOptions options;
  options.bins = {8, 3, 8, 2};
  const SkinModel model;
  const Lut lut =
      buildLut(model, makeLutCondition("led-sphere", RigProfile{}, model.grid()), options);
  cachedLutSearch(lut, FitOptions{}, {}, {}, dir);
  for (const auto& entry : fs::directory_iterator(dir)) {
    std::string bytes = readBack(entry.path());
    bytes.replace(0, bytes.find('\n'), header);
    std::ofstream(entry.path(), std::ios::binary | std::ios::trunc) << bytes;
  }
  std::string said;
  const auto again = cachedLutSearch(
      lut, FitOptions{}, {}, [&](const std::string& m) { said = m; }, dir);
  const std::string d = dir.string();
  if (const auto at = said.find(d); at != std::string::npos) said.replace(at, d.size(), "DIR");
  return {!again->treeFromCache && !said.empty(), said.empty() ? "used without a word" : said};
}

// An 8 × 8 Antera export in the scratch folder: an sRGB albedo with `channels` channels and
// pigmentation and redness maps, `constantPigmentation` making the first a flat 0.5.
AnteraInputs anteraExport(const std::string& name, int channels, bool constantPigmentation) {
  const auto image = [&](const std::string& file, int c, auto value) {
    Image img;
    img.width = img.height = 8;
    img.channels = c;
    img.pixels.resize(64 * static_cast<std::size_t>(c));
    for (std::size_t p = 0; p < 64; ++p)
      for (int k = 0; k < c; ++k) img.at(p, k) = value(p, k);
    const fs::path path = scratchDir() / (name + "-" + file);
    writeImage(path, img, PixelFormat::UInt8);
    return path.string();
  };
  AnteraInputs in;
  in.albedo = image("albedo.png", channels, [](std::size_t p, int k) {
    return 0.55f + 0.002f * static_cast<float>(p) - 0.1f * static_cast<float>(k);
  });
  in.pigmentation.path = image("pigmentation.png", 1, [&](std::size_t p, int) {
    return constantPigmentation ? 0.5f : 0.3f + 0.005f * static_cast<float>(p);
  });
  in.redness.path = image("redness.png", 1, [](std::size_t p, int) {
    return 0.2f + 0.004f * static_cast<float>(p % 9);
  });
  return in;
}

Outcome anteraImport(int channels, bool constantPigmentation,
                     std::initializer_list<std::string_view> needles) {
  const SkinModel model;
  const RigProfile rig;
  LutBuildOptions options;
  options.bins = {8, 3, 8, 2};
  const Lut lut =
      buildLut(model, makeLutCondition(rig.anteraIlluminant, rig, model.grid()), options);
  const AnteraInputs in =
      anteraExport(constantPigmentation ? "flat" : "grey", channels, constantPigmentation);
  return errorContaining([&] { importAntera(model, rig, lut, in, AnteraMode::Augmented); },
                         needles);
}

// An Argyll-style CGATS spectrum whose SPECTRAL_BANDS keyword says `bands`.
std::string cgatsWithBands(const std::string& bands) {
  return "SPECT\nKEYWORD \"SPECTRAL_BANDS\"\nSPECTRAL_BANDS \"" + bands +
         "\"\nNUMBER_OF_FIELDS 4\nBEGIN_DATA_FORMAT\nSAMPLE_ID SPEC_400 SPEC_410 SPEC_420\n"
         "END_DATA_FORMAT\nNUMBER_OF_SETS 1\nBEGIN_DATA\np1 0.1 0.2 0.3\nEND_DATA\n";
}

std::vector<Case> cgatsCases() {
  std::vector<Case> out;
  // Casting these to a count was undefined behaviour (UBSan flags it).
  for (const char* bands : {"1e300", "nan", "-3"})
    out.push_back({"CGATS reader", std::string("SPECTRAL_BANDS ") + bands,
                   "error naming the keyword", [bands] {
                     return errorContaining(
                         [&] { parseCgatsTable(cgatsWithBands(bands), "bands.sp"); },
                         {"bands.sp", "SPECTRAL_BANDS says"});
                   }});
  out.push_back(
      {"CGATS reader", "SPECTRAL_BANDS 3 with 3 SPEC fields", "read", [] {
         return succeeds([] {
           return std::to_string(
                      parseCgatsTable(cgatsWithBands("3"), "bands.sp").wavelengths.size()) +
                  " bands";
         });
       }});
  return out;
}

std::vector<Case> cacheCases() {
  return {
      {"Antera import", "a constant pigmentation map", "error: the map is constant",
       [] { return anteraImport(3, true, {"pigmentation map is constant"}); }},
      {"Antera import", "a grey (one-channel) albedo", "error naming the albedo file",
       [] {
         return anteraImport(1, false, {"grey-albedo.png", "a grey image"});
       }},
      {"kd-tree cache", "a header line that is not JSON", "reported and rebuilt",
       [] { return damagedSearchCache("{not json"); }},
      {"kd-tree cache", "a header for another LUT", "reported and rebuilt",
       [] { return damagedSearchCache(R"({"format": "skinstudio-lut-search", "version": 1})"); }},
  };
}

}  // namespace

std::vector<Case> readerCases() {
  std::vector<Case> all;
  for (auto part : {fileKindCases(), jsonCases(), deepDocumentCases(), typeAndRangeCases(),
                    sessionCases(), imageCases(), cgatsCases(), cacheCases()})
    all.insert(all.end(), part.begin(), part.end());
  return all;
}

}  // namespace skin::hard
