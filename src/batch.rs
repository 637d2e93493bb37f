//! [`RenderBatch`]: several worlds, each stepped by its own thread, rendered in one
//! submission. Each member thread asks for its world's images after every step; the batch
//! renders when every member has asked, so the fixed costs of a submission and a readback are
//! shared by all of them ([`Renderer::render_many`]), and each world gets exactly the images it
//! would get rendered alone: what a chain does never depends on the batch it ran in.

use std::collections::HashMap;
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::ThreadId;

use playtable_render::{CameraSpec, Item, Lighting, RenderStats, Renderer, View};
use playtable_sim::World;

use crate::env::{camera_specs, items, scene_lighting, CameraImage, EnvError};

/// A renderer shared by the threads of one worker, each stepping one world.
pub struct RenderBatch {
    state: Mutex<State>,
    rendered: Condvar,
}

struct State {
    renderer: Renderer,
    /// Threads that will ask for images before the batch renders.
    members: usize,
    pending: Vec<Request>,
    /// Rendered images (or the batch's error) by ticket, until their thread takes them.
    ready: HashMap<u64, Result<Vec<CameraImage>, String>>,
    next_ticket: u64,
    /// Each member thread's place in the submission, from its first request on.
    seats: HashMap<ThreadId, usize>,
}

struct Request {
    ticket: u64,
    seat: usize,
    names: Vec<String>,
    cameras: Vec<CameraSpec>,
    items: Vec<Item>,
    lighting: Lighting,
}

/// A member's place in a batch: joined when made, left when dropped (also when its thread
/// unwinds), so the others never wait for a thread that has stopped.
pub struct Membership {
    batch: Arc<RenderBatch>,
}

impl Drop for Membership {
    fn drop(&mut self) {
        let mut s = self.batch.lock();
        s.members = s.members.saturating_sub(1);
        self.batch.render_if_complete(&mut s);
    }
}

impl RenderBatch {
    /// A batch around `renderer`, with no members yet.
    pub fn new(renderer: Renderer) -> RenderBatch {
        RenderBatch {
            state: Mutex::new(State {
                renderer,
                members: 0,
                pending: Vec::new(),
                ready: HashMap::new(),
                next_ticket: 0,
                seats: HashMap::new(),
            }),
            rendered: Condvar::new(),
        }
    }

    /// The renderer back, once no thread uses the batch.
    pub fn into_renderer(self) -> Renderer {
        match self.state.into_inner() {
            Ok(s) => s.renderer,
            Err(poisoned) => poisoned.into_inner().renderer,
        }
    }

    /// Joins the calling thread: from now on the batch waits for its requests.
    pub fn join(self: &Arc<Self>) -> Membership {
        self.lock().members += 1;
        Membership {
            batch: Arc::clone(self),
        }
    }

    /// Renders every camera of `world` with the other members' worlds, once all of them
    /// have asked; blocks until then. The caller must be a member.
    pub fn images(&self, world: &World) -> Result<Vec<CameraImage>, EnvError> {
        // The world's part of the work is done before taking the lock.
        let specs = camera_specs(world)?;
        let (names, cameras) = specs.into_iter().unzip();
        let request = Request {
            ticket: 0,
            seat: 0,
            names,
            cameras,
            items: items(world),
            lighting: scene_lighting(world),
        };
        let mut s = self.lock();
        let ticket = s.next_ticket;
        s.next_ticket += 1;
        let next_seat = s.seats.len();
        let seat = *s
            .seats
            .entry(std::thread::current().id())
            .or_insert(next_seat);
        s.pending.push(Request {
            ticket,
            seat,
            ..request
        });
        self.render_if_complete(&mut s);
        loop {
            if let Some(result) = s.ready.remove(&ticket) {
                return result.map_err(EnvError::Batch);
            }
            s = match self.rendered.wait(s) {
                Ok(g) => g,
                Err(poisoned) => poisoned.into_inner(),
            };
        }
    }

    /// What the renderer drew in the batch's last submission.
    pub fn last_stats(&self) -> RenderStats {
        self.lock().renderer.last_stats()
    }

    fn lock(&self) -> MutexGuard<'_, State> {
        // A member that panicked while holding the lock left the state consistent (every
        // change under the lock is a single push, insert or count), so it is used on.
        match self.state.lock() {
            Ok(g) => g,
            Err(poisoned) => poisoned.into_inner(),
        }
    }

    /// Renders the pending requests when every member has made one.
    fn render_if_complete(&self, s: &mut State) {
        if s.pending.is_empty() || s.pending.len() < s.members {
            return;
        }
        let mut pending = std::mem::take(&mut s.pending);
        // In the order of the members' seats, not of their requests' arrival: the renderer
        // keeps still cameras' images per place in the submission, so a world must keep its
        // place from step to step (in arrival order, eval --worlds 4 ran at 450 steps/s
        // against 705 for --worlds 1, its static cameras drawing everything every step).
        pending.sort_by_key(|r| r.seat);
        let views: Vec<View<'_>> = pending
            .iter()
            .map(|r| View {
                items: &r.items,
                cameras: &r.cameras,
                lighting: r.lighting,
            })
            .collect();
        match s.renderer.render_many(&views) {
            Ok(frames) => {
                for (r, frames) in pending.iter().zip(frames) {
                    let images = r
                        .names
                        .iter()
                        .zip(&r.cameras)
                        .zip(frames)
                        .map(|((name, spec), frame)| CameraImage {
                            name: name.clone(),
                            spec: *spec,
                            frame,
                        })
                        .collect();
                    s.ready.insert(r.ticket, Ok(images));
                }
            }
            Err(e) => {
                let message = e.to_string();
                for r in &pending {
                    s.ready.insert(r.ticket, Err(message.clone()));
                }
            }
        }
        self.rendered.notify_all();
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Barrier;

    use playtable_sim::Scene;

    use super::*;

    #[test]
    fn members_keep_their_place_so_still_cameras_keep_their_images() {
        // Two worlds that differ (their blocks lie apart) and do not move, rendered together
        // with each thread asking first in turn: every submission draws exactly what the two
        // would draw rendered alone, each with its own renderer (from the second frame on,
        // over their kept images of the desk and the blocks). In the order the requests came
        // in, the worlds would trade places every frame and their static cameras would draw
        // the blocks again.
        let scene = Scene::load("D").unwrap();
        let batch = Arc::new(RenderBatch::new(Renderer::new().expect("an adapter")));
        let members: Vec<Membership> = (0..2).map(|_| batch.join()).collect();
        let after_each = Barrier::new(2);
        let draws: Vec<Vec<(u64, u64)>> = std::thread::scope(|s| {
            let threads: Vec<_> = members
                .into_iter()
                .enumerate()
                .map(|(seed, member)| {
                    let (batch, scene, after_each) = (&batch, &scene, &after_each);
                    s.spawn(move || {
                        let mut world = World::new(scene).unwrap();
                        world.reset_random(seed as u64).unwrap();
                        let mut alone = Renderer::new().unwrap();
                        let mut draws = Vec::new();
                        for step in 0..6 {
                            if (step + seed) % 2 == 1 {
                                std::thread::sleep(std::time::Duration::from_millis(20));
                            }
                            batch.images(&world).unwrap();
                            let together = batch.last_stats().draws;
                            crate::env::render_worlds(&mut alone, &[&world]).unwrap();
                            draws.push((together, alone.last_stats().draws));
                            after_each.wait();
                        }
                        drop(member);
                        draws
                    })
                })
                .collect();
            threads.into_iter().map(|t| t.join().unwrap()).collect()
        });
        for step in 0..6 {
            let (together, first) = draws[0][step];
            let (_, second) = draws[1][step];
            assert_eq!(together, first + second, "step {step}: {draws:?}");
        }
    }
}
