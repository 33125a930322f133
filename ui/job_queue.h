#pragma once
// Long work for the GUI: core jobs run one after another on a worker thread (each job's own
// parallelFor uses every core), never on the UI thread. Progress, ETA, errors and results come
// back to the UI thread; every job can be cancelled, queued ones before they start.
#include <QObject>
#include <QString>
#include <QThreadPool>
#include <functional>
#include <memory>
#include <vector>

#include "core/jobs/job.h"

namespace skin::ui {

class JobQueue : public QObject {
  Q_OBJECT
 public:
  // The work runs on the worker thread; the function it returns (may be empty) runs afterwards on
  // the UI thread, so results travel by capture rather than through shared state.
  using Work = std::function<std::function<void()>(const JobContext&)>;
  enum class State { Queued, Running, Done, Failed, Cancelled };
  struct Info {
    int id = 0;
    QString title;
    State state = State::Queued;
    QString stage;
    double fraction = 0;
    double etaSeconds = -1;  // unknown until a few percent are done
    double seconds = 0;      // running time so far, or in all once finished
    QString error;
  };

  explicit JobQueue(QObject* parent = nullptr);
  ~JobQueue() override;  // cancels everything and waits for the running job

  int submit(const QString& title, Work work);
  void cancel(int id);
  void cancelAll();
  bool busy() const;
  Info info(int id) const;         // a pruned or unknown id: state Cancelled, empty title
  std::vector<Info> jobs() const;  // in submission order
  // Processes events until no job is queued or running, or the timeout passes.
  bool waitForIdle(int timeoutMs);
  // Threads jobs ran on (for the test that no job runs on the UI thread).
  const QObject* lastWorkerThread() const { return lastWorkerThread_; }

 signals:
  void changed(int id);
  void finished(int id, bool ok, const QString& error);
  void idle();

 private:
  struct Job;
  Job* find(int id) const;
  void start(Job& job);
  void report(int id, double fraction, const QString& stage, double seconds);
  void prune();
  static constexpr std::size_t kKeptFinished = 200;

  QThreadPool pool_;
  std::vector<std::shared_ptr<Job>> jobs_;
  int nextId_ = 1;
  const QObject* lastWorkerThread_ = nullptr;
};

QString jobStateName(JobQueue::State s);
// "1 min 05 s", "12 s", "0.4 s".
QString formatSeconds(double seconds);

}  // namespace skin::ui
