// Renders the SVG application icon to the PNG sizes of the hicolor theme at build time, so that
// the PNGs cannot drift from the SVG. Build tool only; skinstudio itself does not link Qt SVG.
//   skin_render_icon ICON.svg OUT_DIR SIZE...   writes OUT_DIR/SIZExSIZE.png

#include <QDir>
#include <QFile>
#include <QGuiApplication>
#include <QImage>
#include <QPainter>
#include <QSvgRenderer>

#include <cstdio>

int main(int argc, char** argv) {
  if (argc < 4) {
    std::fprintf(stderr, "usage: skin_render_icon ICON.svg OUT_DIR SIZE...\n");
    return 2;
  }
  // QSvgRenderer needs a QGuiApplication for its fonts; the offscreen platform needs no display.
  qputenv("QT_QPA_PLATFORM", "offscreen");
  QGuiApplication app(argc, argv);
  QSvgRenderer svg(QString::fromLocal8Bit(argv[1]));
  if (!svg.isValid()) {
    std::fprintf(stderr, "skin_render_icon: %s: not a valid SVG\n", argv[1]);
    return 1;
  }
  const QDir out(QString::fromLocal8Bit(argv[2]));
  if (!out.mkpath(".")) {
    std::fprintf(stderr, "skin_render_icon: %s: cannot create the folder\n", argv[2]);
    return 1;
  }
  for (int i = 3; i < argc; ++i) {
    bool ok = false;
    const int size = QString::fromLocal8Bit(argv[i]).toInt(&ok);
    if (!ok || size < 8 || size > 1024) {
      std::fprintf(stderr, "skin_render_icon: size '%s' is not a whole number in [8, 1024]\n",
                   argv[i]);
      return 2;
    }
    QImage image(size, size, QImage::Format_ARGB32_Premultiplied);
    image.fill(Qt::transparent);
    {
      QPainter painter(&image);
      painter.setRenderHint(QPainter::Antialiasing);
      svg.render(&painter);
    }
    const QString name = QString("%1x%1.png").arg(size);
    // Write beside the target and rename, so that an interrupted build leaves no torn PNG.
    const QString target = out.filePath(QString("%1x%1.png").arg(size));
    const QString part = target + ".part";
    if (!image.save(part, "PNG") ||
        std::rename(QFile::encodeName(part).constData(), QFile::encodeName(target).constData())) {
      std::fprintf(stderr, "skin_render_icon: cannot write %s\n", qPrintable(target));
      return 1;
    }
  }
  return 0;
}
