// The reference test: every documentation path named in the project's sources and docs exists.
// It walks the source tree (no git), reads the text files the project keeps (code, CMake,
// scripts, packaging, resources, README.md, docs/*.md) and checks
//   - every "docs/<path>" named anywhere: the file or folder exists in the repository;
//   - every bare "<name>.md" (a citation without a folder): docs/<name>.md, <name>.md at the top
//     or beside the citing file exists;
//   - every other relative path ending in ".md": it resolves from the top or the citing file;
//   - no citation of the design-input folders outside the repository ("shared/docs/...");
//   - every markdown link in a .md file, "](target)" and "](target#anchor)": the target exists
//     relative to the linking file, and an anchor names one of the target's headings.
// Each failure names the file, the line and the missing path.
#include <QDir>
#include <QDirIterator>
#include <QFile>
#include <QFileInfo>
#include <QRegularExpression>
#include <QSet>
#include <QStringList>
#include <QtTest>
#include <algorithm>

namespace {

struct Problem {
  QString file;  // relative to the root
  int line = 0;
  QString message;
};

// Each problem on a line of its own (QVERIFY2 would cut a long message short), and a summary.
QString describe(const QList<Problem>& problems) {
  for (const Problem& p : problems)
    qWarning().noquote() << QString("%1:%2: %3").arg(p.file).arg(p.line).arg(p.message);
  return QString("%1 reference(s) that do not resolve, listed above").arg(problems.size());
}

// The line (1-based) of character offset `at` in `text`.
int lineOf(const QString& text, qsizetype at) {
  return int(QStringView(text).left(at).count(u'\n')) + 1;
}

// GitHub's anchor for a heading: lower case, punctuation dropped, spaces to hyphens.
QString anchorOf(const QString& heading) {
  QString out;
  for (const QChar c : heading.trimmed().toLower()) {
    if (c.isLetterOrNumber() || c == u'-' || c == u'_')
      out += c;
    else if (c == u' ')
      out += u'-';
  }
  return out;
}

// The text with fenced code blocks and inline code spans blanked (line breaks kept), so that
// link syntax inside code is not read as a link.
QString withoutCode(const QString& text) {
  QString out = text;
  bool fenced = false;
  qsizetype start = 0;
  while (start <= out.size()) {
    qsizetype end = out.indexOf(u'\n', start);
    if (end < 0) end = out.size();
    const bool fence = QStringView(out).mid(start, end - start).trimmed().startsWith(u"```");
    if (fenced || fence) {
      for (qsizetype i = start; i < end; ++i) out[i] = u' ';
    } else {
      bool inCode = false;
      for (qsizetype i = start; i < end; ++i) {
        if (out[i] == u'`') inCode = !inCode;
        if (inCode || out[i] == u'`') out[i] = u' ';
      }
    }
    if (fence) fenced = !fenced;
    start = end + 1;
  }
  return out;
}

// The anchors of a markdown file's headings (outside fenced code blocks), with GitHub's "-1",
// "-2" suffixes for repeated headings.
QSet<QString> anchorsOf(const QString& text) {
  QSet<QString> anchors;
  QHash<QString, int> seen;
  static const QRegularExpression heading(R"(^#{1,6}\s+(.*?)\s*#*\s*$)");
  bool fenced = false;
  for (const QString& line : text.split(u'\n')) {
    if (line.trimmed().startsWith(u"```")) fenced = !fenced;
    const QRegularExpressionMatch m = heading.match(line);
    if (fenced || !m.hasMatch()) continue;
    const QString a = anchorOf(m.captured(1));
    const int n = seen.value(a, 0);
    seen[a] = n + 1;
    anchors.insert(n == 0 ? a : QString("%1-%2").arg(a).arg(n));
  }
  return anchors;
}

// What the checks need to know about the tree: which paths exist and each markdown file's text.
class Tree {
 public:
  virtual ~Tree() = default;
  virtual bool exists(const QString& relative) const = 0;  // file or folder
  virtual QString markdown(const QString& relative) const = 0;
};

class DiskTree final : public Tree {
 public:
  explicit DiskTree(QString root) : root_(std::move(root)) {}
  bool exists(const QString& relative) const override {
    return QFileInfo::exists(root_ + u'/' + relative);
  }
  QString markdown(const QString& relative) const override {
    QFile f(root_ + u'/' + relative);
    if (!f.open(QIODevice::ReadOnly)) return {};
    return QString::fromUtf8(f.readAll());
  }

 private:
  QString root_;
};

// `path` (relative to `fromDir`, itself relative to the root) as a clean root-relative path;
// empty when it leaves the repository.
QString resolve(const QString& fromDir, const QString& path) {
  const QString joined = QDir::cleanPath(fromDir.isEmpty() ? path : fromDir + u'/' + path);
  if (joined == ".." || joined.startsWith("../") || joined.startsWith(u'/')) return {};
  return joined;
}

QString trimTrailingPunctuation(QString s) {
  while (!s.isEmpty() && QStringView(u".,;:").contains(s.back())) s.chop(1);
  return s;
}

// The path checks on one file's text.
QList<Problem> checkPaths(const QString& file, const QString& text, const Tree& tree) {
  QList<Problem> problems;
  const QString dir = QFileInfo(file).path() == "." ? QString() : QFileInfo(file).path();
  auto report = [&](qsizetype at, const QString& message) {
    problems.append({file, lineOf(text, at), message});
  };

  // "docs/<path>" wherever it stands, also at the end of a longer path (an installed copy of
  // docs/ names the same files). A pattern ("docs/<name>.md", "docs/*.md") names no one file.
  static const QRegularExpression docsPath(R"((?<![A-Za-z0-9_.\-])docs/([A-Za-z0-9_./\-]*))");
  for (auto it = docsPath.globalMatch(text); it.hasNext();) {
    const QRegularExpressionMatch m = it.next();
    const QChar next = m.capturedEnd() < text.size() ? text[m.capturedEnd()] : QChar();
    if (QStringView(u"<*{$%").contains(next)) continue;
    if (QStringView(text).left(m.capturedStart()).endsWith(u"shared/")) continue;  // below
    const QString path = trimTrailingPunctuation("docs/" + m.captured(1));
    if (!tree.exists(QDir::cleanPath(path)))
      report(m.capturedStart(), QString("names %1, which does not exist").arg(path));
  }

  // Design notes kept outside the repository are not a citation a reader can follow.
  static const QRegularExpression outside(R"((?<![A-Za-z0-9_.\-/])shared/(docs|data|seed)/\S*)");
  for (auto it = outside.globalMatch(text); it.hasNext();) {
    const QRegularExpressionMatch m = it.next();
    report(m.capturedStart(), QString("cites %1, which is outside the repository")
                                  .arg(trimTrailingPunctuation(m.captured(0))));
  }

  // Other relative paths to markdown files: from the top or from the citing file's folder.
  static const QRegularExpression mdPath(
      R"((?<![A-Za-z0-9_.\-/])((?:\.\.?/|[A-Za-z0-9_\-]+/)+[A-Za-z0-9_.\-]+\.md)(?![A-Za-z0-9_\-]))");
  for (auto it = mdPath.globalMatch(text); it.hasNext();) {
    const QRegularExpressionMatch m = it.next();
    const QString path = m.captured(1);
    if (path.contains("docs/") || path.startsWith("shared/")) continue;  // checked above
    const QString fromTop = resolve({}, path), fromHere = resolve(dir, path);
    if (!(!fromTop.isEmpty() && tree.exists(fromTop)) &&
        !(!fromHere.isEmpty() && tree.exists(fromHere)))
      report(m.capturedStart(), QString("names %1, which does not exist").arg(path));
  }

  // A bare "<name>.md": a doc, a top-level file, or a file beside the citing one.
  static const QRegularExpression bare(
      R"((?<![A-Za-z0-9_.\-/])([A-Za-z0-9_\-]+\.md)(?![A-Za-z0-9_\-]))");
  for (auto it = bare.globalMatch(text); it.hasNext();) {
    const QRegularExpressionMatch m = it.next();
    const QString name = m.captured(1);
    if (!tree.exists("docs/" + name) && !tree.exists(name) && !tree.exists(resolve(dir, name)))
      report(m.capturedStart(),
             QString("cites %1, which is neither docs/%1 nor a file of the repository").arg(name));
  }
  std::stable_sort(problems.begin(), problems.end(),
                   [](const Problem& a, const Problem& b) { return a.line < b.line; });
  return problems;
}

// The link checks on one markdown file.
QList<Problem> checkLinks(const QString& file, const QString& text, const Tree& tree) {
  QList<Problem> problems;
  const QString dir = QFileInfo(file).path() == "." ? QString() : QFileInfo(file).path();
  const QString plain = withoutCode(text);
  static const QRegularExpression link(R"(\]\(([^()\s]+)(?:\s+"[^"]*")?\))");
  for (auto it = link.globalMatch(plain); it.hasNext();) {
    const QRegularExpressionMatch m = it.next();
    const QString target = m.captured(1);
    if (target.contains("://") || target.startsWith("mailto:")) continue;
    const qsizetype hash = target.indexOf(u'#');
    const QString path = hash < 0 ? target : target.left(hash);
    const QString anchor = hash < 0 ? QString() : target.mid(hash + 1);
    // Math such as "H⁻¹[G](r)" reads like a link; a link target names a file or an anchor.
    if (!path.isEmpty() && !path.contains(u'.') && !path.contains(u'/')) continue;
    const int line = lineOf(text, m.capturedStart());
    const QString resolved = path.isEmpty() ? file : resolve(dir, path);
    if (resolved.isEmpty() || !tree.exists(resolved)) {
      problems.append({file, line, QString("links to %1, which does not exist").arg(path)});
      continue;
    }
    if (!anchor.isEmpty() && resolved.endsWith(".md") &&
        !anchorsOf(tree.markdown(resolved)).contains(anchor))
      problems.append(
          {file, line, QString("links to %1#%2: %1 has no such heading").arg(resolved, anchor)});
  }
  return problems;
}

// The files the checks read, relative to the root: the project's text files, without build
// trees, the git folder, fuzz corpora and binary data.
QStringList projectFiles(const QString& root) {
  static const QStringList folders = {"core",    "hardware",  "ui",        "app",  "tests",
                                      "scripts", "packaging", "resources", "docs", ".ci"};
  static const QSet<QString> suffixes = {"cpp", "h",  "hpp", "c",     "cmake",   "py",  "sh",
                                         "md",  "in", "xml", "rules", "desktop", "csv", "json"};
  static const QStringList skipped = {"tests/fuzz/corpus", "tests/fuzz/regressions", "tests/data",
                                      "docs/images"};
  QStringList files = {"CMakeLists.txt", "README.md", "CMakePresets.json"};
  for (const QString& folder : folders) {
    QDirIterator it(root + u'/' + folder, QDir::Files | QDir::Hidden, QDirIterator::Subdirectories);
    while (it.hasNext()) {
      const QString relative = QDir(root).relativeFilePath(it.next());
      if (std::any_of(skipped.begin(), skipped.end(),
                      [&](const QString& s) { return relative.startsWith(s + u'/'); }))
        continue;
      // This file's own examples are bad references on purpose.
      if (relative == "tests/test_docs.cpp") continue;
      const QFileInfo info(relative);
      const bool noSuffix = info.suffix().isEmpty() &&
                            (relative.startsWith("scripts/") || relative.startsWith(".ci/") ||
                             relative.startsWith("packaging/"));
      if (info.fileName() == "CMakeLists.txt" || noSuffix || suffixes.contains(info.suffix()))
        files << relative;
    }
  }
  files.sort();
  return files;
}

// An in-memory tree for the checks' own tests.
class FakeTree final : public Tree {
 public:
  QHash<QString, QString> files;
  bool exists(const QString& relative) const override {
    if (files.contains(relative)) return true;
    for (auto it = files.keyBegin(); it != files.keyEnd(); ++it)
      if (it->startsWith(relative + u'/')) return true;
    return false;
  }
  QString markdown(const QString& relative) const override { return files.value(relative); }
};

}  // namespace

class DocsTest : public QObject {
  Q_OBJECT
  const QString root_ = QStringLiteral(SKIN_SOURCE_DIR);

 private slots:
  // The checks find what they are for (on a tree made up here, so that they are tested whatever
  // the repository holds).
  void checksCatchBadReferences() {
    FakeTree tree;
    tree.files = {{"docs/model.md", "# Model\n## The two layers\ntext\n"},
                  {"docs/images/fit.png", ""},
                  {"README.md", "see [the model](docs/model.md)"},
                  {"core/a.cpp", ""}};
    const QString code =
        "// docs/model.md §2, docs/missing.md, docs/images/fit.png\n"
        "// numerics.md §5 and model.md\n"
        "// shared/docs/anything.md\n"
        "// core/nowhere.md, core/a.cpp, docs/<name>.md, docs/*.md\n";
    const QList<Problem> p = checkPaths("core/a.cpp", code, tree);
    QCOMPARE(p.size(), 4);
    QCOMPARE(p[0].line, 1);
    QVERIFY(p[0].message.contains("docs/missing.md"));
    QCOMPARE(p[1].line, 2);
    QVERIFY(p[1].message.contains("numerics.md"));
    QCOMPARE(p[2].line, 3);
    QVERIFY(p[2].message.contains("outside the repository"));
    QCOMPARE(p[3].line, 4);
    QVERIFY(p[3].message.contains("core/nowhere.md"));

    const QString doc =
        "[a](model.md) [b](model.md#the-two-layers) [c](images/fit.png)\n"
        "[d](gone.md)\n"
        "[e](model.md#no-such-heading) [f](../README.md) [g](../../outside.md)\n"
        "`[h](in-code.md)` R(r) = H[G](r) [i](https://example.org/x.md)\n"
        "```\n[j](fenced.md)\n```\n";
    const QList<Problem> l = checkLinks("docs/x.md", doc, tree);
    QCOMPARE(l.size(), 3);
    QCOMPARE(l[0].line, 2);
    QVERIFY(l[0].message.contains("gone.md"));
    QCOMPARE(l[1].line, 3);
    QVERIFY(l[1].message.contains("no such heading"));
    QCOMPARE(l[2].line, 3);
    QVERIFY(l[2].message.contains("outside.md"));
  }

  void anchorsFollowGitHub() {
    const QSet<QString> a = anchorsOf(
        "# Search trees (LUT cache, version 1)\n## `skinnn` files\n```\n# not a heading\n```\n"
        "## Notes\n## Notes\n");
    QVERIFY(a.contains("search-trees-lut-cache-version-1"));
    QVERIFY(a.contains("skinnn-files"));
    QVERIFY(a.contains("notes"));
    QVERIFY(a.contains("notes-1"));
    QVERIFY(!a.contains("not-a-heading"));
  }

  // The walk reads the project: the docs and the sources are there.
  void walkFindsTheProject() {
    const QStringList files = projectFiles(root_);
    QVERIFY2(files.contains("docs/architecture.md"), qPrintable(root_));
    QVERIFY(files.contains("core/CMakeLists.txt"));
    QVERIFY(files.contains("tests/test_cli.cpp"));
    QVERIFY(files.size() > 200);
  }

  void everyNamedPathExists() {
    const DiskTree tree(root_);
    QList<Problem> problems;
    for (const QString& file : projectFiles(root_)) {
      QFile f(root_ + u'/' + file);
      QVERIFY2(f.open(QIODevice::ReadOnly), qPrintable(file));
      problems += checkPaths(file, QString::fromUtf8(f.readAll()), tree);
    }
    QVERIFY2(problems.isEmpty(), qPrintable(describe(problems)));
  }

  void everyMarkdownLinkResolves() {
    const DiskTree tree(root_);
    QList<Problem> problems;
    for (const QString& file : projectFiles(root_)) {
      if (!file.endsWith(".md")) continue;
      problems += checkLinks(file, tree.markdown(file), tree);
    }
    QVERIFY2(problems.isEmpty(), qPrintable(describe(problems)));
  }
};

QTEST_GUILESS_MAIN(DocsTest)
#include "test_docs.moc"
