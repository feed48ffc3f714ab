//! The Web Worker that reads large tree files off the page's thread
//! (`ddt_viewer::load::tree_worker`; trunk builds it beside the explorer).

fn main() {
    #[cfg(target_arch = "wasm32")]
    {
        console_error_panic_hook::set_once();
        ddt_viewer::load::tree_worker::serve();
    }
}
