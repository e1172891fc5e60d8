//! What the probe does besides moving: paint the CFV, erase it, record a demonstration. Each
//! action is on while its key is held in its workflow step (unless a panel has the keyboard),
//! or while a panel's tick latches it ([`LatchProbeAction`]); leaving the step turns it off and
//! clears the latch. The CFV and curves plugins read [`ProbeAction`]; one latch serves them all.

use std::marker::PhantomData;

use bevy::prelude::*;
use rpar_schedule::Step;

use crate::PointerCaptured;

/// A kind of probe action: its key and the workflow step it belongs to.
pub trait ProbeActionKind: Send + Sync + 'static {
    /// The key that holds it on.
    const KEY: KeyCode;
    /// The step in which the key counts (and on leaving which the action stops).
    const STEP: Step;
}

/// Paint the CFV with the probe sphere (Space, in the paint step).
pub struct Paint;
impl ProbeActionKind for Paint {
    const KEY: KeyCode = KeyCode::Space;
    const STEP: Step = Step::PaintCfv;
}

/// Erase the CFV around the probe tip (X, in the paint step).
pub struct Erase;
impl ProbeActionKind for Erase {
    const KEY: KeyCode = KeyCode::KeyX;
    const STEP: Step = Step::PaintCfv;
}

/// Record the probe tip as a demonstration (Space, in the demonstrate step).
pub struct Record;
impl ProbeActionKind for Record {
    const KEY: KeyCode = KeyCode::Space;
    const STEP: Step = Step::Demonstrate;
}

/// Whether action `A` is on this frame, and whether a panel latched it.
#[derive(Resource, Debug)]
pub struct ProbeAction<A: ProbeActionKind> {
    /// On this frame (key held or latched).
    pub active: bool,
    /// Latched on by a panel.
    pub latched: bool,
    kind: PhantomData<fn() -> A>,
}

impl<A: ProbeActionKind> Default for ProbeAction<A> {
    fn default() -> Self {
        Self {
            active: false,
            latched: false,
            kind: PhantomData,
        }
    }
}

/// Latch action `A` on or off (a panel's tick, a script).
#[derive(Message, Debug)]
pub struct LatchProbeAction<A: ProbeActionKind> {
    /// On or off.
    pub on: bool,
    kind: PhantomData<fn() -> A>,
}

impl<A: ProbeActionKind> LatchProbeAction<A> {
    /// The latch on or off.
    pub fn new(on: bool) -> Self {
        Self {
            on,
            kind: PhantomData,
        }
    }
}

impl<A: ProbeActionKind> Clone for LatchProbeAction<A> {
    fn clone(&self) -> Self {
        Self::new(self.on)
    }
}

/// Registers action `A`: its state, its latch message and the systems that keep it.
pub fn add_probe_action<A: ProbeActionKind>(app: &mut App) {
    app.init_resource::<ProbeAction<A>>()
        .add_message::<LatchProbeAction<A>>()
        .add_systems(
            Update,
            update_action::<A>.in_set(crate::MarkersSystems::Input),
        )
        .add_systems(OnExit(A::STEP), stop_action::<A>);
}

fn update_action<A: ProbeActionKind>(
    keys: Option<Res<ButtonInput<KeyCode>>>,
    captured: Option<Res<PointerCaptured>>,
    step: Option<Res<State<Step>>>,
    mut latches: MessageReader<LatchProbeAction<A>>,
    mut action: ResMut<ProbeAction<A>>,
) {
    let mut latched = action.latched;
    for l in latches.read() {
        latched = l.on;
    }
    let in_step = step.is_some_and(|s| *s.get() == A::STEP);
    let free = !captured.is_some_and(|c| c.keyboard);
    let held = in_step && free && keys.is_some_and(|k| k.pressed(A::KEY));
    let active = latched || held;
    if action.latched != latched || action.active != active {
        action.latched = latched;
        action.active = active;
    }
}

fn stop_action<A: ProbeActionKind>(mut action: ResMut<ProbeAction<A>>) {
    *action = ProbeAction::default();
}
