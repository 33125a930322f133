// A capture session's files as `capture verify`, resume's state check and the fit of a session
// read them (capture::session::verify, stateOf, viewPairs), never closing or resuming: those write
// and remove files. Built twice (tests/fuzz/CMakeLists.txt): fuzz_capture_session puts the input
// in session.json beside a fixed journal, fuzz_capture_journal puts it in journal.jsonl beside a
// fixed session.json.
#include "hardware/capture/capture_session.h"
#include "tests/fuzz/fuzz_support.h"

namespace {

namespace fs = std::filesystem;

// A two-camera session of the two-light preset, as `capture session` writes it (shortened).
constexpr std::string_view kSessionJson = R"({"cameras":[
{"name":"EMU800D0001","serial":"EMU800D0001","product":"Canon EOS 800D","port":"ptpip:127.0.0.1:1:1"},
{"name":"EMU800D0002","serial":"EMU800D0002","product":"Canon EOS 800D","port":"ptpip:127.0.0.1:2:2"}],
"format":"skinstudio-capture-session","version":1,"operator":"fuzz","subject":"",
"preset":{"expected_file_mib":8.0,"exposure":{"max_clipped_fraction":0.02,"min_p99":0.05},
"files_per_camera":1,"format":"skinstudio-capture-preset","name":"two-light","settle_ms":50,
"steps":[{"light":"d65m","preset":"d65m","role":"broadband"},
{"light":"d65m-blue","preset":"d65m-blue","role":"blue-mix"}],"trigger":"software","version":1},
"state":"complete"}
)";

// Its journal: the first step complete on both cameras, the second on one.
constexpr std::string_view kJournal =
    R"({"cameras":2,"event":"session-open","preset":"two-light"}
{"event":"step-begin","light":"d65m","shot":1,"step":0}
{"bytes":4,"camera":"EMU800D0001","event":"file","light":"d65m","path":"EMU800D0001/a.jpg","serial":"EMU800D0001","sha256":"41e5787e9f28562d07b891b1816b492309d646c0f2829743fa4963a9f9cc1d61","shot":1,"step":0}
{"bytes":4,"camera":"EMU800D0002","event":"file","light":"d65m","path":"EMU800D0002/a.jpg","serial":"EMU800D0002","sha256":"41e5787e9f28562d07b891b1816b492309d646c0f2829743fa4963a9f9cc1d61","shot":1,"step":0}
{"event":"step-end","step":0}
{"event":"step-begin","light":"d65m-blue","shot":2,"step":1}
{"bytes":4,"camera":"EMU800D0001","event":"file","light":"d65m-blue","path":"EMU800D0001/b.jpg","serial":"EMU800D0001","sha256":"41e5787e9f28562d07b891b1816b492309d646c0f2829743fa4963a9f9cc1d61","shot":2,"step":1}
{"event":"exposure","path":"EMU800D0001/b.jpg","problem":"underexposed"}
)";

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view input = skin::fuzz::asText(data, size);
  const fs::path dir = skin::fuzz::scratch() / "session";
  std::error_code ec;
  fs::remove_all(dir, ec);
  for (const char* f : {"EMU800D0001/a.jpg", "EMU800D0002/a.jpg", "EMU800D0001/b.jpg"})
    skin::fuzz::writeScratch(std::string("session/") + f, "jpeg");
  skin::fuzz::writeScratch("session/session.json", kSessionJson);
  skin::fuzz::writeScratch("session/journal.jsonl", kJournal);
#ifdef SKIN_FUZZ_JOURNAL
  skin::fuzz::writeScratch("session/journal.jsonl", input);
#else
  skin::fuzz::writeScratch("session/session.json", input);
#endif
  skin::fuzz::expectRejectionOnly([&] { (void)skin::capture::session::verify(dir).toJson(); });
  skin::fuzz::expectRejectionOnly([&] { (void)skin::capture::session::stateOf(dir); });
  skin::fuzz::expectRejectionOnly([&] { (void)skin::capture::session::viewPairs(dir); });
  return 0;
}
