//! The label tab (`?label=URL`): a person labels a pool's pairs ([`session`], shown by [`view`]
//! with [`snippet_view`] and [`cartpole_drawing`]), the session persists ([`storage`]), and a
//! tree learns from the answers ([`training`], on ddt-learn, the code `ddt-train` trains with)
//! in a Web Worker ([`worker`], its messages [`wire`]) or, where none starts, in slices between
//! the page's frames; both follow one policy ([`schedule`]). [`actions`] is what the page does
//! on each event; [`state`] its signals. With `?invite=` the tab is the label service's client
//! ([`service_batches`] joins and opens batches, [`service_link`] keeps and sends the answers,
//! [`remote`] their pure part, [`service_io`] the browser's side, [`service_view`] its line).

pub mod actions;
pub mod cartpole_drawing;
pub mod remote;
pub mod schedule;
pub mod service_batches;
pub mod service_io;
pub mod service_link;
pub mod service_view;
pub mod session;
pub mod snippet_view;
pub mod state;
pub mod storage;
pub mod training;
pub mod view;
pub mod wire;
pub mod worker;
