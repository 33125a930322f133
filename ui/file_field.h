#pragma once
// A line edit for a file name with a Browse… button beside it, as every form here uses.
#include <QString>

class QLineEdit;
class QWidget;

namespace skin::ui {

// The row holding `edit` and its button; the file dialog starts in the edit's folder.
QWidget* fileField(QLineEdit* edit, QWidget* parent, const QString& filter = QString());

}  // namespace skin::ui
