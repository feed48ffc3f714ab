//! Getting trees in: [`loading`] (bundled examples, `?tree=URL`, the file picker, drag and drop),
//! read off the page's thread by [`tree_worker`], started before the app mounts by
//! [`early_tree`], over [`fetching`]; the URL hash kept in step with `crate::state::url_state`.

pub mod early_tree;
pub mod fetching;
pub mod loading;
pub mod tree_worker;
