//! The Web Worker that trains the label tab's tree off the page's thread
//! (`ddt_viewer::label::worker`; trunk builds it beside the explorer).

fn main() {
    #[cfg(target_arch = "wasm32")]
    {
        console_error_panic_hook::set_once();
        ddt_viewer::label::worker::serve();
    }
}
