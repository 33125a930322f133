#pragma once
// The About box: version and every attribution of the shipped data (the NOTICE file, compiled in).
#include <QDialog>

namespace skin::ui {

class AboutDialog : public QDialog {
  Q_OBJECT
 public:
  explicit AboutDialog(QWidget* parent = nullptr);
  QString noticeText() const;
};

// The NOTICE text compiled into the binary.
QString embeddedNotice();

}  // namespace skin::ui
