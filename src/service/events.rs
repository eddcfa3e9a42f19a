//! Server-sent events of a job (`GET /api/jobs/{id}/events`): `progress` events while it waits
//! and runs, each with the job's monotonic event id, then one final `result` (the result JSON)
//! or `error` event (`{"status", "error"}`), after which the stream ends. A client that
//! reconnects with `Last-Event-ID` gets only newer events: the current state if it changed,
//! and the final event if it has not seen it.

use std::convert::Infallible;
use std::time::Duration;

use axum::response::sse::{Event, KeepAlive, Sse};
use futures::Stream;
use serde_json::json;
use tokio::sync::watch;

use super::job::{JobRecord, Status};
use super::queue::Snapshot;
use super::store::Store;

/// Where the stream of one job stands.
struct Cursor {
    id: String,
    store: Store,
    rx: Option<watch::Receiver<Snapshot>>,
    shutdown: watch::Receiver<bool>,
    /// Id of the last event the client has.
    last: Option<u64>,
    done: bool,
}

fn progress_event(id: &str, snap: &Snapshot) -> Event {
    let fraction = snap.progress.as_ref().map_or(0.0, |p| p.fraction);
    let data = json!({
        "job": id,
        "status": snap.status,
        "fraction": fraction,
        "current": snap.progress,
    });
    Event::default()
        .event("progress")
        .id(snap.seq.to_string())
        .data(data.to_string())
}

/// The final event of a finished job.
fn final_event(job: &JobRecord) -> Event {
    let e = Event::default().id(job.event_seq.to_string());
    match (job.status, &job.result) {
        (Status::Succeeded, Some(result)) => e.event("result").data(result.as_str()),
        _ => e.event("error").data(
            json!({
                "job": job.id,
                "status": job.status,
                "error": job.error.clone().unwrap_or_else(|| job.status.as_str().to_string()),
            })
            .to_string(),
        ),
    }
}

impl Cursor {
    fn is_new(&self, seq: u64) -> bool {
        self.last.is_none_or(|l| seq > l)
    }

    /// The next event to send, or `None` when the stream is over.
    async fn next(&mut self) -> Option<Event> {
        loop {
            if self.done {
                return None;
            }
            let Some(rx) = self.rx.as_mut() else {
                return self.final_from_store().await;
            };
            let snap = rx.borrow_and_update().clone();
            if snap.status.is_terminal() {
                self.rx = None;
                continue;
            }
            if self.last.is_none_or(|l| snap.seq > l) {
                self.last = Some(snap.seq);
                return Some(progress_event(&self.id, &snap));
            }
            tokio::select! {
                changed = rx.changed() => {
                    if changed.is_err() {
                        self.rx = None;
                    }
                }
                _ = self.shutdown.changed() => {
                    self.done = true;
                }
            }
        }
    }

    /// The job is not live any more: send its final event from the store.
    async fn final_from_store(&mut self) -> Option<Event> {
        self.done = true;
        let id = self.id.clone();
        let job = self.store.call(move |s| s.get(&id)).await.ok().flatten()?;
        if job.status.is_terminal() && self.is_new(job.event_seq) {
            self.last = Some(job.event_seq);
            return Some(final_event(&job));
        }
        None
    }
}

/// The event stream of job `id` (which must exist).
pub fn job_stream(
    id: String,
    store: Store,
    rx: Option<watch::Receiver<Snapshot>>,
    shutdown: watch::Receiver<bool>,
    last: Option<u64>,
) -> Sse<impl Stream<Item = Result<Event, Infallible>>> {
    let cursor = Cursor {
        id,
        store,
        rx,
        shutdown,
        last,
        done: false,
    };
    let stream =
        futures::stream::unfold(
            cursor,
            |mut c| async move { c.next().await.map(|e| (Ok(e), c)) },
        );
    Sse::new(stream).keep_alive(KeepAlive::new().interval(Duration::from_secs(15)))
}
