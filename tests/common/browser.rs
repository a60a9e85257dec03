//! Headless Chromium for the browser tests, driven through the DevTools protocol.

use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use headless_chrome::protocol::cdp::types::Event;
use headless_chrome::protocol::cdp::{Log, Runtime};
use headless_chrome::{Browser, LaunchOptions, Tab};

/// The Chromium to drive: `$CHROMIUM`, else the first of the usual names on `PATH`.
pub fn chromium() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("CHROMIUM").map(PathBuf::from) {
        return p.is_file().then_some(p);
    }
    let path = std::env::var_os("PATH")?;
    for dir in std::env::split_paths(&path) {
        for name in ["chromium", "chromium-browser", "google-chrome", "chrome"] {
            let p = dir.join(name);
            if p.is_file() {
                return Some(p);
            }
        }
    }
    None
}

/// The browser, or `None` (after a loud message) when there is none and this is not CI.
pub fn browser() -> Option<Browser> {
    let Some(path) = chromium() else {
        let msg =
            "no Chromium found (set $CHROMIUM or install Debian's `chromium`); the browser test \
                   of the trial viewer did not run";
        if std::env::var("CI").is_ok_and(|v| v == "true") {
            panic!("{msg}: CI must run it (.ci/run installs chromium)");
        }
        eprintln!("\n\n*** SKIPPED: {msg} ***\n");
        return None;
    };
    let opts = LaunchOptions::default_builder()
        .path(Some(path))
        .headless(true)
        // Chromium refuses its sandbox when run as root (as CI does).
        .sandbox(false)
        .window_size(Some((1400, 1150)))
        .idle_browser_timeout(Duration::from_secs(120))
        .build()
        .expect("launch options");
    Some(Browser::new(opts).expect("starting Chromium"))
}

/// Collects console errors, uncaught exceptions and error-level log entries of a tab.
pub fn error_collector(tab: &Tab) -> Arc<Mutex<Vec<String>>> {
    let errors = Arc::new(Mutex::new(Vec::new()));
    let sink = errors.clone();
    tab.enable_log().expect("Log.enable");
    tab.enable_runtime().expect("Runtime.enable");
    tab.add_event_listener(Arc::new(move |e: &Event| {
        let msg = match e {
            Event::RuntimeConsoleAPICalled(c)
                if c.params.Type == Runtime::ConsoleAPICalledEventTypeOption::Error =>
            {
                Some(format!("console.error: {:?}", c.params.args))
            }
            Event::RuntimeExceptionThrown(x) => Some(format!(
                "exception: {} {:?}",
                x.params.exception_details.text, x.params.exception_details.exception
            )),
            Event::LogEntryAdded(l) if l.params.entry.level == Log::LogEntryLevel::Error => {
                Some(format!("log: {}", l.params.entry.text))
            }
            _ => None,
        };
        if let Some(m) = msg {
            sink.lock().unwrap().push(m);
        }
    }))
    .expect("listener");
    errors
}

/// Evaluates `js` (an expression) and returns its value, which must be a string.
pub fn eval_string(tab: &Tab, js: &str) -> String {
    let v = tab
        .evaluate(js, false)
        .unwrap_or_else(|e| panic!("{js}: {e}"));
    match v.value {
        Some(serde_json::Value::String(s)) => s,
        other => panic!("{js} gave {other:?}"),
    }
}

/// Shows that the collector sees an error when there is one (so that its silence later means
/// something), then empties it.
pub fn probe(tab: &Tab, errors: &Arc<Mutex<Vec<String>>>) {
    tab.navigate_to("data:text/html,<script>console.error('probe')</script>")
        .unwrap()
        .wait_until_navigated()
        .unwrap();
    std::thread::sleep(Duration::from_millis(300));
    assert!(
        errors.lock().unwrap().iter().any(|e| e.contains("probe")),
        "the console-error collector saw nothing: {:?}",
        errors.lock().unwrap()
    );
    errors.lock().unwrap().clear();
}
