#include "ui/about_dialog.h"

#include <QDialogButtonBox>
#include <QLabel>
#include <QPlainTextEdit>
#include <QVBoxLayout>

#include "resources/embedded_resources.h"

namespace skin::ui {

QString embeddedNotice() {
  const auto* notice = resources::findEmbedded("NOTICE");
  return notice ? QString::fromUtf8(notice->data, static_cast<qsizetype>(notice->size)) : QString();
}

AboutDialog::AboutDialog(QWidget* parent) : QDialog(parent) {
  setWindowTitle(tr("About skinstudio"));
  auto* layout = new QVBoxLayout(this);
  auto* title = new QLabel(tr("<b>skinstudio %1</b><br>Practical measurement and reconstruction of "
                              "spectral skin reflectance (Gitlina et al., EGSR 2020).")
                               .arg(QStringLiteral(SKIN_VERSION)),
                           this);
  title->setWordWrap(true);
  layout->addWidget(title);
  auto* notice = new QPlainTextEdit(embeddedNotice(), this);
  notice->setObjectName(QStringLiteral("notice"));
  notice->setReadOnly(true);
  notice->setMinimumSize(640, 400);
  layout->addWidget(notice);
  auto* buttons = new QDialogButtonBox(QDialogButtonBox::Close, this);
  connect(buttons, &QDialogButtonBox::rejected, this, &QDialog::reject);
  layout->addWidget(buttons);
}

QString AboutDialog::noticeText() const {
  return findChild<QPlainTextEdit*>(QStringLiteral("notice"))->toPlainText();
}

}  // namespace skin::ui
