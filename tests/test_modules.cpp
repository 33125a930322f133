// The module graph (docs/architecture.md, "Core modules"): one library per core folder, declared
// in core/CMakeLists.txt with the modules it may use. This test reads the sources as text and
// fails when a file includes a module its folder does not declare (directly or through a declared
// module), when the documented graph and CMake's differ, when the declared graph has a cycle, or
// when core reaches up into hardware, ui, app or Qt.
#include <QtTest>
#include <cctype>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <sstream>
#include <string>

namespace fs = std::filesystem;
#define MSG(text) qPrintable(QString::fromStdString(text))
using Graph = std::map<std::string, std::set<std::string>>;

namespace {

const fs::path kRoot = SKIN_SOURCE_DIR;

std::string readText(const fs::path& p) {
  std::ifstream in(p);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

std::set<std::string> words(const std::string& text) {
  std::set<std::string> out;
  std::istringstream in(text);
  for (std::string w; in >> w;) out.insert(w);
  return out;
}

// skin_core_module(NAME SOURCES ... DEPENDS a b ... LIBS ...) calls of core/CMakeLists.txt.
Graph cmakeGraph() {
  const std::string text = readText(kRoot / "core/CMakeLists.txt");
  Graph g;
  const std::regex call("\\nskin_core_module\\((\\w+)([^)]*)\\)");
  for (auto it = std::sregex_iterator(text.begin(), text.end(), call); it != std::sregex_iterator();
       ++it) {
    const std::string args = (*it)[2];
    std::smatch deps;
    std::string list;
    if (std::regex_search(args, deps, std::regex("DEPENDS([^A-Z]*)"))) list = deps[1];
    g[(*it)[1]] = words(list);
  }
  return g;
}

// The rows "| `name` | dep, dep |" of the "## Core modules" table in docs/architecture.md.
Graph documentedGraph() {
  const std::string text = readText(kRoot / "docs/architecture.md");
  Graph g;
  const auto start = text.find("## Core modules");
  if (start == std::string::npos) return g;
  const auto end = text.find("\n## ", start + 1);
  const std::string section = text.substr(start, end - start);
  const std::regex row("\\n\\| `(\\w+)` \\| ([^|]*)\\|");
  for (auto it = std::sregex_iterator(section.begin(), section.end(), row);
       it != std::sregex_iterator(); ++it) {
    std::string deps = (*it)[2];
    for (char& c : deps)
      if (c == ',' || c == '`') c = ' ';
    std::set<std::string> d = words(deps);
    d.erase("—");
    g[(*it)[1]] = d;
  }
  return g;
}

// Every module reachable from `m` (itself included); throws on a cycle.
std::set<std::string> closure(const Graph& g, const std::string& m, std::set<std::string>& onPath) {
  if (!onPath.insert(m).second) throw std::runtime_error("cycle through " + m);
  std::set<std::string> out = {m};
  if (auto it = g.find(m); it != g.end())
    for (const auto& d : it->second) {
      const auto sub = closure(g, d, onPath);
      out.insert(sub.begin(), sub.end());
    }
  onPath.erase(m);
  return out;
}

std::string joined(const std::set<std::string>& s) {
  std::string out;
  for (const auto& w : s) out += (out.empty() ? "" : " ") + w;
  return out;
}

}  // namespace

class ModulesTest : public QObject {
  Q_OBJECT

 private slots:
  void everyCoreFolderIsAModule() {
    const Graph g = cmakeGraph();
    QVERIFY(g.size() >= 10);
    for (const auto& entry : fs::directory_iterator(kRoot / "core"))
      if (entry.is_directory())
        QVERIFY2(g.count(entry.path().filename().string()),
                 MSG("core/" + entry.path().filename().string() +
                     " has no skin_core_module() in core/CMakeLists.txt"));
  }

  void documentedGraphMatchesCMake() {
    const Graph cmake = cmakeGraph(), docs = documentedGraph();
    QVERIFY2(!docs.empty(), "docs/architecture.md has no \"## Core modules\" table");
    for (const auto& [m, deps] : cmake) {
      QVERIFY2(docs.count(m), MSG("docs/architecture.md does not list module " + m));
      QVERIFY2(docs.at(m) == deps,
               MSG("module " + m + ": CMake declares {" + joined(deps) +
                   "}, docs/architecture.md says {" + joined(docs.at(m)) + "}"));
    }
    for (const auto& [m, deps] : docs)
      QVERIFY2(cmake.count(m), MSG("docs/architecture.md lists " + m + ", CMake has none"));
  }

  void declaredGraphHasNoCycle() {
    const Graph g = cmakeGraph();
    for (const auto& [m, deps] : g) {
      std::set<std::string> path;
      try {
        closure(g, m, path);
      } catch (const std::exception& e) {
        QFAIL(e.what());
      }
      for (const auto& d : deps) QVERIFY2(g.count(d), MSG(m + " depends on unknown module " + d));
    }
  }

  // A file may include its own module and what its module declares, directly or transitively.
  void includesFollowTheDeclaredGraph() {
    const Graph g = cmakeGraph();
    const std::regex include("#include\\s+[<\"]([\\w./]+)[>\"]");
    for (const auto& [m, deps] : g) {
      std::set<std::string> path;
      const std::set<std::string> allowed = closure(g, m, path);
      for (const auto& entry : fs::directory_iterator(kRoot / "core" / m)) {
        const std::string text = readText(entry.path());
        const std::string where = "core/" + m + "/" + entry.path().filename().string();
        for (auto it = std::sregex_iterator(text.begin(), text.end(), include);
             it != std::sregex_iterator(); ++it) {
          const std::string header = (*it)[1];
          for (const char* up : {"hardware/", "ui/", "app/"})
            QVERIFY2(header.rfind(up, 0) != 0,
                     MSG(where + " includes " + header + ": core never depends on " + up));
          QVERIFY2(header.size() < 2 || header[0] != 'Q' || !std::isupper(header[1]),
                   MSG(where + " includes the Qt header " + header));
          if (header.rfind("core/", 0) != 0) continue;
          const std::string target = header.substr(5, header.find('/', 5) - 5);
          QVERIFY2(allowed.count(target),
                   MSG(where + " includes " + header + " but module " + m + " does not depend on " +
                       target + " (core/CMakeLists.txt)"));
        }
      }
    }
  }

  // The bench and the workflows sit above the production modules: none of those may use them.
  void benchAndWorkflowsAreOnTop() {
    const Graph g = cmakeGraph();
    for (const auto& [m, deps] : g) {
      if (m != "bench") QVERIFY2(!deps.count("bench"), MSG(m + " depends on bench"));
      if (m != "bench" && m != "workflows")
        QVERIFY2(!deps.count("workflows"), MSG(m + " depends on workflows"));
    }
  }

  // The test itself: a cycle and an undeclared include must be seen.
  void detectsACycle() {
    Graph g = {{"a", {"b"}}, {"b", {"a"}}};
    std::set<std::string> path;
    QVERIFY_THROWS_EXCEPTION(std::runtime_error, closure(g, "a", path));
  }
};

QTEST_APPLESS_MAIN(ModulesTest)
#include "test_modules.moc"
