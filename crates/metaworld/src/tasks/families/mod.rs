//! Task families: what sibling tasks share, one file per family, named after
//! the model the siblings load (see the `tasks` module doc for the list).
//! A family file holds model ids, reset steps and the observed objects; what
//! differs between siblings comes in from the task file as per-variant
//! constants. SPECs and rewards stay in the task files.

pub mod button_box;
pub mod coffee;
pub mod door_lock;
pub mod drawer;
pub mod faucet;
pub mod handle_box;
pub mod plate;
pub mod puck;
pub mod window;
