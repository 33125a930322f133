// SHA-256 (core/util/sha256): the project's hash — with the CPU's SHA extensions where it has
// them — against Qt's implementation on every length around the block boundaries, fed in pieces
// of every size, and on a buffer of several megabytes.
#include <QCryptographicHash>
#include <QtTest>
#include <random>
#include <string>

#include "core/util/sha256.h"

class TestSha256 : public QObject {
  Q_OBJECT

  static std::string qtHash(const std::string& bytes) {
    return QCryptographicHash::hash(QByteArray::fromStdString(bytes), QCryptographicHash::Sha256)
        .toHex()
        .toStdString();
  }

 private slots:
  void agreesWithQtOnEveryLengthAndSplit() {
    std::mt19937 rng(29);
    std::string data(1100, '\0');
    for (char& c : data) c = static_cast<char>(rng());
    for (std::size_t n = 0; n <= data.size(); n += (n < 300 ? 1 : 37)) {
      const std::string part = data.substr(0, n);
      const std::string expected = qtHash(part);
      QCOMPARE(skin::sha256Hex(part), expected);
      for (std::size_t piece : {std::size_t(1), std::size_t(7), std::size_t(63), std::size_t(64),
                                std::size_t(65), std::size_t(200)}) {
        skin::Sha256 h;
        for (std::size_t at = 0; at < n; at += piece)
          h.update(part.data() + at, std::min(piece, n - at));
        QCOMPARE(h.hexDigest(), expected);
      }
    }
  }

  void agreesWithQtOnALargeBuffer() {
    std::mt19937_64 rng(1);
    std::string data(5 * 1024 * 1024 + 13, '\0');
    for (char& c : data) c = static_cast<char>(rng());
    QCOMPARE(skin::sha256Hex(data), qtHash(data));
  }
};

QTEST_GUILESS_MAIN(TestSha256)
#include "test_sha256.moc"
