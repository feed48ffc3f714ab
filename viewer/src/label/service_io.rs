//! The browser side of the label service's client: requests to the service (same origin: the
//! service serves this page) and the outbox's copy in IndexedDB, one value per annotator, so
//! answers survive a reload, a crash or a closed laptop until the service acknowledges them.

use js_sys::Promise;
use wasm_bindgen::prelude::*;
use wasm_bindgen::JsCast;
use wasm_bindgen_futures::JsFuture;
use web_sys::{IdbDatabase, IdbOpenDbRequest, IdbRequest, IdbTransaction, IdbTransactionMode};

use crate::load::fetching::js_error;

const DB_NAME: &str = "ddt-label-service";
const STORE: &str = "outbox";

/// A reply: status and body. Err: no reply came (offline, or the service is down).
pub async fn request(
    method: &str,
    path: &str,
    token: Option<&str>,
    json: Option<&str>,
) -> Result<(u16, Vec<u8>), String> {
    let window = web_sys::window().ok_or("no window")?;
    let init = web_sys::RequestInit::new();
    init.set_method(method);
    let headers = web_sys::Headers::new().map_err(js_error)?;
    if let Some(t) = token {
        headers
            .set("Authorization", &format!("Bearer {t}"))
            .map_err(js_error)?;
    }
    if let Some(body) = json {
        headers
            .set("Content-Type", "application/json")
            .map_err(js_error)?;
        init.set_body(&JsValue::from_str(body));
    }
    init.set_headers(&headers);
    let req = web_sys::Request::new_with_str_and_init(path, &init).map_err(js_error)?;
    let response: web_sys::Response = JsFuture::from(window.fetch_with_request(&req))
        .await
        .map_err(js_error)?
        .dyn_into()
        .map_err(|_| "not a response")?;
    let buffer = JsFuture::from(response.array_buffer().map_err(js_error)?)
        .await
        .map_err(js_error)?;
    Ok((response.status(), js_sys::Uint8Array::new(&buffer).to_vec()))
}

/// Resolves with `req`'s result once it succeeds.
fn request_done(req: &IdbRequest) -> Promise {
    let req = req.clone();
    Promise::new(&mut |resolve, reject| {
        let r = req.clone();
        let ok = Closure::once_into_js(move |_: web_sys::Event| {
            let _ = resolve.call1(&JsValue::NULL, &r.result().unwrap_or(JsValue::UNDEFINED));
        });
        let failed = Closure::once_into_js(move |_: web_sys::Event| {
            let _ = reject.call1(&JsValue::NULL, &JsValue::from_str("IndexedDB refused"));
        });
        req.set_onsuccess(Some(ok.unchecked_ref()));
        req.set_onerror(Some(failed.unchecked_ref()));
    })
}

/// Resolves once `tx` committed (its data is on disk as far as the browser can tell).
fn transaction_done(tx: &IdbTransaction) -> Promise {
    let tx = tx.clone();
    Promise::new(&mut |resolve, reject| {
        let ok = Closure::once_into_js(move |_: web_sys::Event| {
            let _ = resolve.call0(&JsValue::NULL);
        });
        let failed = Closure::once_into_js(move |_: web_sys::Event| {
            let _ = reject.call1(
                &JsValue::NULL,
                &JsValue::from_str("IndexedDB did not commit"),
            );
        });
        tx.set_oncomplete(Some(ok.unchecked_ref()));
        tx.set_onerror(Some(failed.unchecked_ref()));
        tx.set_onabort(Some(failed.unchecked_ref()));
    })
}

async fn database() -> Result<IdbDatabase, String> {
    let factory = web_sys::window()
        .ok_or("no window")?
        .indexed_db()
        .map_err(js_error)?
        .ok_or("this browser keeps no IndexedDB")?;
    let open: IdbOpenDbRequest = factory.open_with_u32(DB_NAME, 1).map_err(js_error)?;
    let upgrade = Closure::<dyn FnMut(web_sys::Event)>::new(move |e: web_sys::Event| {
        let db = e
            .target()
            .and_then(|t| t.dyn_into::<IdbOpenDbRequest>().ok())
            .and_then(|r| r.result().ok())
            .and_then(|v| v.dyn_into::<IdbDatabase>().ok());
        if let Some(db) = db {
            let _ = db.create_object_store(STORE);
        }
    });
    open.set_onupgradeneeded(Some(upgrade.as_ref().unchecked_ref()));
    let db = JsFuture::from(request_done(&open))
        .await
        .map_err(js_error)?;
    drop(upgrade);
    db.dyn_into()
        .map_err(|_| "IndexedDB gave no database".into())
}

/// Stores `text` under `key`, waiting for the commit.
pub async fn save(key: &str, text: &str) -> Result<(), String> {
    let db = database().await?;
    let tx = db
        .transaction_with_str_and_mode(STORE, IdbTransactionMode::Readwrite)
        .map_err(js_error)?;
    let done = transaction_done(&tx);
    tx.object_store(STORE)
        .map_err(js_error)?
        .put_with_key(&JsValue::from_str(text), &JsValue::from_str(key))
        .map_err(js_error)?;
    JsFuture::from(done).await.map_err(js_error)?;
    db.close();
    Ok(())
}

/// The text stored under `key`, if any.
pub async fn load(key: &str) -> Result<Option<String>, String> {
    let db = database().await?;
    let tx = db.transaction_with_str(STORE).map_err(js_error)?;
    let req = tx
        .object_store(STORE)
        .map_err(js_error)?
        .get(&JsValue::from_str(key))
        .map_err(js_error)?;
    let value = JsFuture::from(request_done(&req)).await.map_err(js_error)?;
    db.close();
    Ok(value.as_string())
}
