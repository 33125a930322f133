#include "ui/file_field.h"

#include <QFileDialog>
#include <QFileInfo>
#include <QHBoxLayout>
#include <QLineEdit>
#include <QPushButton>

namespace skin::ui {

QWidget* fileField(QLineEdit* edit, QWidget* parent, const QString& filter) {
  auto* row = new QWidget(parent);
  auto* h = new QHBoxLayout(row);
  h->setContentsMargins(0, 0, 0, 0);
  auto* browse = new QPushButton(QObject::tr("Browse…"), row);
  h->addWidget(edit, 1);
  h->addWidget(browse);
  QObject::connect(browse, &QPushButton::clicked, edit, [edit, filter] {
    const QString f = QFileDialog::getOpenFileName(edit, QObject::tr("Choose a file"),
                                                   QFileInfo(edit->text()).path(), filter);
    if (!f.isEmpty()) edit->setText(f);
  });
  return row;
}

}  // namespace skin::ui
