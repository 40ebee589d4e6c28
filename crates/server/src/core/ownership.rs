//! Who drives the arm: one operator client at a time holds a lease on control.
//!
//! A client becomes the owner with its first accepted input while nobody owns control; each of
//! its accepted inputs renews the lease; it ends when the client releases it explicitly or sends
//! no accepted input for the lease time (the input timeout). Inputs from other clients are
//! refused while the lease runs. Pure bookkeeping, no allocation.

/// What [`Ownership::check`] says about an input from a client.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Admission {
    /// The client owns control.
    Owner,
    /// Nobody owns control: the client may take it with this input. `changed` is true when
    /// another client owned control before (a change of owner drops the clutch).
    Claim {
        /// Whether the previous owner was another client.
        changed: bool,
    },
    /// Another client owns control.
    Refused,
}

/// The control lease.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ownership {
    owner: Option<u64>,
    previous: Option<u64>,
    renewed: f64,
    lease: f64,
}

impl Ownership {
    /// Nobody owns control; a lease lasts `lease` seconds after the owner's last accepted input.
    pub fn new(lease: f64) -> Self {
        Ownership {
            owner: None,
            previous: None,
            renewed: 0.0,
            lease,
        }
    }

    /// The client owning control, if any.
    pub fn owner(&self) -> Option<u64> {
        self.owner
    }

    /// Ends a lease whose owner has been silent for longer than the lease at time `now`
    /// (seconds); returns whether one ended.
    pub fn expire(&mut self, now: f64) -> bool {
        if self.owner.is_some() && now - self.renewed > self.lease + 1e-9 {
            self.previous = self.owner.take();
            true
        } else {
            false
        }
    }

    /// Whether `client` may drive the arm with an input now.
    pub fn check(&self, client: u64) -> Admission {
        match self.owner {
            Some(o) if o == client => Admission::Owner,
            Some(_) => Admission::Refused,
            None => Admission::Claim {
                changed: self.previous.is_some_and(|p| p != client),
            },
        }
    }

    /// Records an accepted input of `client` at `now`: takes control if nobody owns it, renews
    /// the lease if the client owns it (another owner's lease is left alone).
    pub fn accepted(&mut self, client: u64, now: f64) {
        match self.owner {
            None => {
                self.owner = Some(client);
                self.renewed = now;
            }
            Some(o) if o == client => self.renewed = now,
            Some(_) => {}
        }
    }

    /// Ends `client`'s lease, if it owns control; returns whether it did.
    pub fn release(&mut self, client: u64) -> bool {
        if self.owner == Some(client) {
            self.previous = self.owner.take();
            true
        } else {
            false
        }
    }
}
