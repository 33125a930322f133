#include "ui/job_queue.h"

#include <QCoreApplication>
#include <QElapsedTimer>
#include <QLoggingCategory>
#include <QPointer>
#include <QRunnable>
#include <QThread>
#include <QTimer>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <mutex>

#include "core/util/error.h"

Q_LOGGING_CATEGORY(lcJobs, "skinstudio.jobs")

namespace skin::ui {

struct JobQueue::Job {
  Info info;
  Work work;
  CancelToken cancel;
  std::atomic<bool> claimed{false};  // by the worker that runs it, or by a cancel before that
  // Progress arrives from the job's threads; at most one update per 50 ms reaches the UI.
  std::mutex progressMutex;
  double lastReport = -1;
};

namespace {

double secondsSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

JobQueue::JobQueue(QObject* parent) : QObject(parent) {
  pool_.setMaxThreadCount(1);  // one job at a time: each already uses all cores
}

JobQueue::~JobQueue() {
  cancelAll();
  pool_.waitForDone();
}

JobQueue::Job* JobQueue::find(int id) const {
  for (const auto& j : jobs_)
    if (j->info.id == id) return j.get();
  return nullptr;
}

int JobQueue::submit(const QString& title, Work work) {
  auto job = std::make_shared<Job>();
  job->info.id = nextId_++;
  job->info.title = title;
  job->work = std::move(work);
  jobs_.push_back(job);
  qCInfo(lcJobs) << "queued" << title;
  start(*job);
  emit changed(job->info.id);
  return job->info.id;
}

void JobQueue::start(Job& job) {
  const int id = job.info.id;
  std::shared_ptr<Job> keep;
  for (const auto& j : jobs_)
    if (j.get() == &job) keep = j;
  QPointer<JobQueue> self(this);
  pool_.start(QRunnable::create([this, self, keep, id] {
    Job& j = *keep;
    if (j.claimed.exchange(true)) return;  // cancelled while queued: already reported
    const auto t0 = std::chrono::steady_clock::now();
    QMetaObject::invokeMethod(this, [this, keep, id] {
      if (keep->info.state == State::Queued) keep->info.state = State::Running;
      emit changed(id);
    });
    JobContext ctx;
    ctx.cancel = &j.cancel;
    ctx.progress = [this, keep, id, t0](double fraction, const std::string& stage) {
      std::lock_guard lock(keep->progressMutex);
      const double now = secondsSince(t0);
      if (now - keep->lastReport < 0.05 && fraction < 1) return;
      keep->lastReport = now;
      report(id, fraction, QString::fromStdString(stage), now);
    };
    std::function<void()> then;
    QString error;
    State end = State::Done;
    const QObject* thread = QThread::currentThread();
    try {
      then = j.work(ctx);
      if (j.cancel.cancelled()) end = State::Cancelled;
    } catch (const Cancelled&) {
      end = State::Cancelled;
    } catch (const std::exception& e) {
      end = State::Failed;
      error = QString::fromUtf8(e.what());
    }
    const double seconds = secondsSince(t0);
    QMetaObject::invokeMethod(this, [this, keep, id, then, end, error, thread, seconds] {
      lastWorkerThread_ = thread;
      keep->info.state = end;
      keep->info.error = error;
      keep->info.seconds = seconds;
      keep->info.etaSeconds = 0;
      if (end == State::Done) {
        keep->info.fraction = 1;
        if (then) {
          try {
            then();
          } catch (const std::exception& e) {
            keep->info.state = State::Failed;
            keep->info.error = QString::fromUtf8(e.what());
          }
        }
      }
      qCInfo(lcJobs).noquote() << keep->info.title << jobStateName(keep->info.state)
                               << formatSeconds(keep->info.seconds) << keep->info.error;
      emit changed(id);
      emit finished(id, keep->info.state == State::Done, keep->info.error);
      prune();
      if (!busy()) emit idle();
    });
  }));
}

void JobQueue::prune() {
  // Long sessions make many small jobs (edit previews): keep the last kKeptFinished finished ones.
  std::size_t finished = 0;
  for (const auto& j : jobs_)
    finished += j->info.state != State::Queued && j->info.state != State::Running;
  for (auto it = jobs_.begin(); finished > kKeptFinished && it != jobs_.end();) {
    const State st = (*it)->info.state;
    if (st != State::Queued && st != State::Running) {
      it = jobs_.erase(it);
      --finished;
    } else {
      ++it;
    }
  }
}

void JobQueue::report(int id, double fraction, const QString& stage, double seconds) {
  QMetaObject::invokeMethod(this, [this, id, fraction, stage, seconds] {
    Job* j = find(id);
    if (!j || j->info.state != State::Running) return;
    j->info.fraction = std::clamp(fraction, 0.0, 1.0);
    j->info.stage = stage;
    j->info.seconds = seconds;
    // Time left from the rate so far, once enough is done for the rate to mean something.
    j->info.etaSeconds = j->info.fraction > 0.02 && j->info.fraction < 1
                             ? j->info.seconds * (1 - j->info.fraction) / j->info.fraction
                             : -1;
    emit changed(id);
  });
}

void JobQueue::cancel(int id) {
  Job* j = find(id);
  if (!j) return;
  j->cancel.cancel();
  if (!j->claimed.exchange(true)) {  // never started: finished now
    j->info.state = State::Cancelled;
    emit changed(id);
    emit finished(id, false, QString());
    if (!busy()) emit idle();
  }
}

void JobQueue::cancelAll() {
  // By id: a handler of the finished signal may submit new jobs while this runs.
  std::vector<int> ids;
  for (const auto& j : jobs_)
    if (j->info.state == State::Queued || j->info.state == State::Running)
      ids.push_back(j->info.id);
  for (int id : ids) cancel(id);
}

bool JobQueue::busy() const {
  for (const auto& j : jobs_)
    if (j->info.state == State::Queued || j->info.state == State::Running) return true;
  return false;
}

JobQueue::Info JobQueue::info(int id) const {
  if (const Job* j = find(id)) return j->info;
  Info gone;
  gone.id = id;
  gone.state = State::Cancelled;
  return gone;
}

std::vector<JobQueue::Info> JobQueue::jobs() const {
  std::vector<Info> out;
  for (const auto& j : jobs_) out.push_back(j->info);
  return out;
}

bool JobQueue::waitForIdle(int timeoutMs) {
  QElapsedTimer t;
  t.start();
  while (busy() && t.elapsed() < timeoutMs)
    QCoreApplication::processEvents(QEventLoop::AllEvents, 20);
  return !busy();
}

QString jobStateName(JobQueue::State s) {
  switch (s) {
    case JobQueue::State::Queued:
      return "queued";
    case JobQueue::State::Running:
      return "running";
    case JobQueue::State::Done:
      return "done";
    case JobQueue::State::Failed:
      return "failed";
    case JobQueue::State::Cancelled:
      return "cancelled";
  }
  return {};
}

QString formatSeconds(double s) {
  if (s < 0) return "?";
  if (s < 10) return QString::number(s, 'f', 1) + " s";
  if (s < 60) return QString::number(std::lround(s)) + " s";
  const long total = std::lround(s);
  return QString("%1 min %2 s").arg(total / 60).arg(total % 60, 2, 10, QChar('0'));
}

}  // namespace skin::ui
