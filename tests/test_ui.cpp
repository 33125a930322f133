// The About box shows every attribution of the shipped data (NOTICE compiled in).
#include <QtTest>

#include "ui/about_dialog.h"

class UiTest : public QObject {
  Q_OBJECT
 private slots:
  void aboutShowsEveryAttribution() {
    skin::ui::AboutDialog dialog;
    dialog.show();
    QVERIFY(QTest::qWaitForWindowExposed(&dialog));
    const QString text = dialog.noticeText();
    for (const char* needle :
         {"S. Prahl, Oregon Medical Laser Center", "N. Ohta (1997)", "X-Rite (2016)", "Weta FX",
          "Apache License 2.0", "CIE 015:2018", "Sarna & H. M. Swartz", "Aravind Krishnaswamy",
          "Colour Developers", "CIE daylight basis"})
      QVERIFY2(text.contains(QString::fromUtf8(needle)), needle);
    QVERIFY(!dialog.grab().isNull());
  }
};

QTEST_MAIN(UiTest)
#include "test_ui.moc"
