//! [`RenderBatch`]: several worlds, each stepped by its own thread, rendered in one
//! submission. Each member thread asks for its world's images after every step; the batch
//! renders when every member has asked, so the fixed costs of a submission and a readback are
//! shared by all of them ([`Renderer::render_many`]), and each world gets exactly the images it
//! would get rendered alone: what a chain does never depends on the batch it ran in.

use std::collections::HashMap;
use std::sync::{Arc, Condvar, Mutex, MutexGuard};

use playtable_render::{CameraSpec, Item, Lighting, Renderer, View};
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
}

struct Request {
    ticket: u64,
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
            names,
            cameras,
            items: items(world),
            lighting: scene_lighting(world),
        };
        let mut s = self.lock();
        let ticket = s.next_ticket;
        s.next_ticket += 1;
        s.pending.push(Request { ticket, ..request });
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
        let pending = std::mem::take(&mut s.pending);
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
