//! The routes and their handlers. Every route is GET (axum answers HEAD with GET's headers and
//! any other method with 405 and an `Allow` header); nothing here writes.

use std::sync::Arc;

use axum::Router;
use axum::body::Bytes;
use axum::extract::{Path, RawQuery, State};
use axum::http::{StatusCode, header};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::get;

use super::background::BackgroundError;
use super::cache::ChartKey;
use super::live::LineSnapshot;
use super::metrics;
use super::picture;
use super::shared::Shared;
use super::{DEFAULT_LIMIT, MAX_LIMIT, page};
use crate::measurand::Measurand;
use crate::store::ResultRecord;
use crate::toml_file::{InputKind, read_bounded};

/// Size of the placeholder picture.
const PLACEHOLDER_SIZE: (u32, u32) = (640, 360);

type AppState = State<Arc<Shared>>;

/// The router over `shared`.
pub(super) fn router(shared: Arc<Shared>) -> Router {
    Router::new()
        .route("/", get(status_page))
        .route("/api/status", get(api_status))
        .route("/api/results", get(api_results))
        .route("/metrics", get(prometheus))
        .route("/last.png", get(last_png))
        .route("/profile.png", get(profile_png))
        .route("/chart/{file}", get(chart_png))
        .route("/evidence/{file}", get(evidence_file))
        .with_state(shared)
}

/// A failure inside the server: logged, answered 500 with the message.
fn internal(what: &str, err: impl std::fmt::Display) -> Response {
    tracing::warn!(error = %err, "status page: {what}");
    let message = format!("{what}: {err}\n");
    (StatusCode::INTERNAL_SERVER_ERROR, message).into_response()
}

/// Runs `work` on the page's background thread; a full queue is answered 503.
async fn blocking<T: Send + 'static>(
    shared: &Shared,
    work: impl FnOnce() -> T + Send + 'static,
) -> Result<T, Response> {
    shared.background.run(work).await.map_err(|err| match err {
        BackgroundError::Busy => busy(),
        BackgroundError::Failed => internal("a background task failed", err),
    })
}

/// Answer to a request that found the page's background work full.
fn busy() -> Response {
    (
        StatusCode::SERVICE_UNAVAILABLE,
        [(header::RETRY_AFTER, "1")],
        "busy: try again\n",
    )
        .into_response()
}

async fn newest(shared: &Arc<Shared>, limit: usize) -> Result<Vec<ResultRecord>, Response> {
    let reading = shared.clone();
    blocking(shared, move || reading.results.newest(limit))
        .await?
        .map_err(|err| internal("cannot read the results", err))
}

/// `/?chart=width`: the dimension whose chart the page shows (anything else: the default).
fn chosen_chart(query: Option<&str>) -> Option<&str> {
    query?
        .split('&')
        .find_map(|pair| pair.strip_prefix("chart="))
}

async fn status_page(State(shared): AppState, RawQuery(query): RawQuery) -> Response {
    let records = match newest(&shared, DEFAULT_LIMIT).await {
        Ok(records) => records,
        Err(response) => return response,
    };
    let live = shared.live();
    let dimension = page::chart_dimension(chosen_chart(query.as_deref()), &live.shift);
    let html = page::render(&live, &records, shared.settings.refresh_s, dimension);
    Html(html).into_response()
}

async fn api_status(State(shared): AppState) -> Response {
    axum::Json(shared.live()).into_response()
}

/// `limit` from the query: absent → the default; else 1…[`MAX_LIMIT`].
fn parse_limit(query: Option<&str>) -> Result<usize, String> {
    let mut limit = DEFAULT_LIMIT;
    for pair in query.unwrap_or("").split('&').filter(|p| !p.is_empty()) {
        let (key, value) = pair.split_once('=').unwrap_or((pair, ""));
        match key {
            "limit" => {
                limit = value
                    .parse::<usize>()
                    .ok()
                    .filter(|n| (1..=MAX_LIMIT).contains(n))
                    .ok_or_else(|| {
                        format!("limit: `{value}` is not a whole number from 1 to {MAX_LIMIT}")
                    })?;
            }
            _ => return Err(format!("unknown parameter `{key}` (only `limit`)")),
        }
    }
    Ok(limit)
}

async fn api_results(State(shared): AppState, RawQuery(query): RawQuery) -> Response {
    let limit = match parse_limit(query.as_deref()) {
        Ok(limit) => limit,
        Err(message) => return (StatusCode::BAD_REQUEST, message + "\n").into_response(),
    };
    match newest(&shared, limit).await {
        Ok(records) => axum::Json(records).into_response(),
        Err(response) => response,
    }
}

async fn prometheus(State(shared): AppState) -> Response {
    shared.collect_frame_latencies();
    let text = metrics::encode(&shared.registry);
    ([(header::CONTENT_TYPE, metrics::CONTENT_TYPE)], text).into_response()
}

fn png(bytes: Bytes) -> Response {
    (
        [
            (header::CONTENT_TYPE, "image/png"),
            (header::CACHE_CONTROL, "no-store"),
        ],
        bytes,
    )
        .into_response()
}

async fn last_png(State(shared): AppState) -> Response {
    let reading = shared.clone();
    let bytes = blocking(&shared, move || {
        let rendered = reading.picture.as_ref().and_then(|p| p.last_picture_png());
        let found = rendered.or_else(|| {
            let records = reading.results.newest(DEFAULT_LIMIT).ok()?;
            picture::newest_evidence(&records)
        });
        // Every answer with the same picture shares one buffer (issue 26: a flood's answers
        // each held a copy).
        match found {
            Some(found) => reading.pictures.last.share(found),
            None => reading.pictures.no_picture.get_or_draw((), || {
                let (width, height) = PLACEHOLDER_SIZE;
                picture::placeholder_png(width, height, "no picture yet")
            }),
        }
    })
    .await;
    match bytes {
        Ok(bytes) => png(bytes),
        Err(response) => response,
    }
}

/// The last profiled tread's stations against the nominal band; a placeholder without one.
async fn profile_png(State(shared): AppState) -> Response {
    let reading = shared.clone();
    let bytes = blocking(&shared, move || {
        let records = reading.results.newest(DEFAULT_LIMIT).ok();
        records
            .as_deref()
            .and_then(super::profile_picture::newest_profiled)
            .and_then(super::profile_picture::profile_png)
            .unwrap_or_else(|| {
                let (width, height) = PLACEHOLDER_SIZE;
                picture::placeholder_png(width, height, "no profiled tread yet")
            })
    })
    .await;
    match bytes {
        Ok(bytes) => png(bytes.into()),
        Err(response) => response,
    }
}

/// `length.png` → the dimension.
fn chart_dimension(file: &str) -> Option<Measurand> {
    file.strip_suffix(".png").and_then(Measurand::from_name)
}

async fn chart_png(State(shared): AppState, Path(file): Path<String>) -> Response {
    let Some(dimension) = chart_dimension(&file) else {
        let message = "no such chart: use /chart/length.png, width.png or thickness.png\n";
        return (StatusCode::NOT_FOUND, message).into_response();
    };
    let recipe_id = LineSnapshot::take(&shared.line).status.active_recipe_id;
    let (values, recipe) = shared.results.chart_values(recipe_id, dimension);
    // Drawn once per key (a new piece changes it); a flood is answered from the kept one
    // without queueing for the background thread.
    let key = ChartKey::new(dimension, &values, recipe.as_ref());
    if let Some(bytes) = shared.pictures.charts.get(&key) {
        return png(bytes);
    }
    let drawing = shared.clone();
    match blocking(&shared, move || {
        drawing.pictures.charts.get_or_draw(key, || {
            picture::chart_png(dimension, &values, recipe.as_ref())
        })
    })
    .await
    {
        Ok(bytes) => png(bytes),
        Err(response) => response,
    }
}

/// `row1234_report.png` → (1234, the report); `row1234_top.ply` → (1234, the cloud).
fn evidence_name(file: &str) -> Option<(i64, bool)> {
    let rest = file.strip_prefix("row")?;
    let (id, report) = match rest.strip_suffix("_report.png") {
        Some(id) => (id, true),
        None => (rest.strip_suffix("_top.ply")?, false),
    };
    Some((id.parse().ok()?, report))
}

/// A result's evidence file, as its history row links it: only the files the store names for
/// one of the newest results are served, never a path from the request.
async fn evidence_file(State(shared): AppState, Path(file): Path<String>) -> Response {
    let Some((id, report)) = evidence_name(&file) else {
        let message = "no such evidence: use /evidence/row<ID>_report.png or row<ID>_top.ply\n";
        return (StatusCode::NOT_FOUND, message).into_response();
    };
    let reading = shared.clone();
    let found = blocking(&shared, move || {
        let records = reading.results.newest(MAX_LIMIT).ok()?;
        let record = records.into_iter().find(|r| r.id == id)?;
        let path = if report {
            record.evidence_report
        } else {
            record.evidence_cloud
        }?;
        // Bounded and never blocking: a FIFO put in the evidence folder must not hold the
        // page's one background thread.
        read_bounded(std::path::Path::new(&path), InputKind::Evidence).ok()
    })
    .await;
    let kind = if report {
        "image/png"
    } else {
        "application/octet-stream"
    };
    match found {
        Ok(Some(bytes)) => (
            [
                (header::CONTENT_TYPE, kind),
                (header::CACHE_CONTROL, "no-store"),
            ],
            bytes,
        )
            .into_response(),
        Ok(None) => {
            let message = format!(
                "row {id}: no such evidence among the newest {MAX_LIMIT} results (not kept, or \
                 pruned)\n"
            );
            (StatusCode::NOT_FOUND, message).into_response()
        }
        Err(response) => response,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn evidence_names_give_the_row_and_the_kind() {
        assert_eq!(evidence_name("row1234_report.png"), Some((1234, true)));
        assert_eq!(evidence_name("row7_top.ply"), Some((7, false)));
        for bad in [
            "row_report.png",
            "row1234.png",
            "../etc/passwd",
            "rowx_top.ply",
            "1_top.ply",
        ] {
            assert_eq!(evidence_name(bad), None, "{bad}");
        }
    }

    #[test]
    fn limits_are_checked_and_named() {
        assert_eq!(parse_limit(None), Ok(DEFAULT_LIMIT));
        assert_eq!(parse_limit(Some("limit=3")), Ok(3));
        assert_eq!(parse_limit(Some("limit=1000")), Ok(1000));
        for bad in ["limit=abc", "limit=0", "limit=1001", "limit=", "limit=-1"] {
            let err = parse_limit(Some(bad)).expect_err(bad);
            assert!(err.starts_with("limit:"), "{err}");
        }
        assert!(parse_limit(Some("since=x")).is_err());
    }

    #[test]
    fn chart_files_name_a_dimension() {
        assert_eq!(chart_dimension("width.png"), Some(Measurand::Width));
        assert_eq!(chart_dimension("width"), None);
        assert_eq!(chart_dimension("depth.png"), None);
    }
}
