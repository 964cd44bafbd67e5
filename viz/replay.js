// crane-pin replay: the plot panel beside meshcat's scene, the simulated time, and the animation's controls.
// `viewer` is the MeshCat.Viewer of meshcat's page; clip time 0 is the first sample time t_start, so the simulated
// time is t_start + clip time. The page plays on open; #t=9.0 opens it at that simulated time, #t=9.0&paused paused.
// window.cranePinReplay exposes the state to tests: ready, simTime(), seek(t), timeToX(t), plotBox().
(function () {
  "use strict";
  const replay = JSON.parse(document.getElementById("crane-pin-replay").textContent);
  const readout = document.getElementById("crane-pin-time");
  const canvas = document.getElementById("crane-pin-canvas");
  const cursor = document.getElementById("crane-pin-cursor");
  const clipDuration = (replay.n_frames - 1) / replay.fps; // [s] the last frame's clip time
  const tEnd = replay.t_start + clipDuration;
  const margin = { left: 62, right: 12, top: 8, bottom: 28, gap: 22 }; // [CSS px]
  const colors = ["#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2"];
  const api = { ready: false };
  window.cranePinReplay = api;

  function animator() {
    return window.viewer && window.viewer.animator;
  }

  function clipTime() {
    const a = animator();
    if (!a) {
      return 0;
    }
    // the clips share one clock; an action's own time also follows seeks made outside the time slider
    return a.actions.length > 0 ? a.actions[0].time : a.time;
  }

  function simTime() {
    return replay.t_start + clipTime();
  }

  function showClipTime(clip) {
    // Every animated node takes the clip's value at `clip` [s], whatever a scene command wrote to it before.
    // three.js (r129 in meshcat 0.3.2) writes a track's value to its node only when it differs from the value of
    // the mixer's previous update (PropertyMixer.apply compares accu0 with accu1): once paused, mixer.update(0)
    // never undoes a still pose (set_transform) that lands after the seek. Stopping an action hands its bindings
    // back; playing it again reads each node's current value as the binding's original state (saveOriginalState,
    // accu0 = accu1 = that value), so the seek's update writes every value that differs from what the node holds.
    const a = animator();
    for (const action of a.actions) {
      action.stop(); // also rewinds the action and clears a finished clip's pause
      action.play(); // the animator's clock is not touched: a paused replay stays paused
    }
    a.seek(clip); // action.time = clip, mixer.update(0), set_dirty()
    a.display_progress(clip);
  }

  function seek(t) {
    showClipTime(Math.max(0, Math.min(clipDuration, t - replay.t_start)));
  }

  // ---------------------------------------------------------------------------------------------- the plots
  function plotBox() {
    const width = canvas.clientWidth;
    const height = canvas.clientHeight;
    return { left: margin.left, right: width - margin.right, top: margin.top, bottom: height - margin.bottom };
  }

  function timeToX(t) {
    const box = plotBox();
    return box.left + ((t - replay.t_start) / (tEnd - replay.t_start || 1)) * (box.right - box.left);
  }

  function xToTime(x) {
    const box = plotBox();
    return replay.t_start + ((x - box.left) / (box.right - box.left)) * (tEnd - replay.t_start);
  }

  function niceTicks(low, high, count) {
    const span = high - low || Math.abs(high) || 1;
    const raw = span / count;
    const power = Math.pow(10, Math.floor(Math.log10(raw)));
    const step = [1, 2, 2.5, 5, 10].map((f) => f * power).find((s) => s >= raw);
    const ticks = [];
    for (let v = Math.ceil(low / step) * step; v <= high + 1e-9 * span; v += step) {
      ticks.push(Math.abs(v) < 1e-12 * span ? 0 : v);
    }
    return ticks;
  }

  function format(v) {
    const a = Math.abs(v);
    return a !== 0 && (a >= 1e5 || a < 1e-3) ? v.toExponential(1) : String(Number(v.toPrecision(4)));
  }

  function draw() {
    const ratio = window.devicePixelRatio || 1;
    const width = canvas.clientWidth;
    const height = canvas.clientHeight;
    canvas.width = Math.round(width * ratio);
    canvas.height = Math.round(height * ratio);
    const ctx = canvas.getContext("2d");
    ctx.setTransform(ratio, 0, 0, ratio, 0, 0);
    ctx.clearRect(0, 0, width, height);
    ctx.font = "11px system-ui, sans-serif";
    const box = plotBox();
    const series = replay.series;
    const n = Math.max(series.length, 1);
    const panelHeight = (box.bottom - box.top - (n - 1) * margin.gap) / n;
    series.forEach((s, i) => {
      const top = box.top + i * (panelHeight + margin.gap) + 12;
      const bottom = box.top + i * (panelHeight + margin.gap) + panelHeight;
      let low = Infinity;
      let high = -Infinity;
      for (const column of s.y) {
        for (const v of column) {
          if (v !== null) {
            low = Math.min(low, v);
            high = Math.max(high, v);
          }
        }
      }
      if (!isFinite(low)) {
        low = -1;
        high = 1;
      }
      if (high === low) {
        low -= 1;
        high += 1;
      }
      const y = (v) => bottom - ((v - low) / (high - low)) * (bottom - top);
      ctx.strokeStyle = "#ddd";
      ctx.fillStyle = "#555";
      ctx.textAlign = "right";
      ctx.textBaseline = "middle";
      for (const tick of niceTicks(low, high, 4)) {
        ctx.beginPath();
        ctx.moveTo(box.left, y(tick));
        ctx.lineTo(box.right, y(tick));
        ctx.stroke();
        ctx.fillText(format(tick), box.left - 4, y(tick));
      }
      ctx.strokeStyle = "#999";
      ctx.strokeRect(box.left, top, box.right - box.left, bottom - top);
      s.y.forEach((column, k) => {
        ctx.strokeStyle = colors[k % colors.length];
        ctx.lineWidth = 1;
        ctx.beginPath();
        let pen = false;
        column.forEach((v, j) => {
          if (v === null) {
            pen = false;
            return;
          }
          const px = timeToX(s.t[j]);
          if (pen) {
            ctx.lineTo(px, y(v));
          } else {
            ctx.moveTo(px, y(v));
            pen = true;
          }
        });
        ctx.stroke();
      });
      ctx.textAlign = "left";
      ctx.textBaseline = "bottom";
      ctx.fillStyle = "#222";
      const unit = s.unit ? ` [${s.unit}]` : "";
      let x = box.left;
      ctx.fillText(s.label + unit, x, top - 1);
      x += ctx.measureText(s.label + unit + "  ").width;
      s.columns.forEach((name, k) => {
        if (name) {
          ctx.fillStyle = colors[k % colors.length];
          ctx.fillText(name, x, top - 1);
          x += ctx.measureText(name + " ").width;
        }
      });
    });
    ctx.fillStyle = "#555";
    ctx.textAlign = "center";
    ctx.textBaseline = "top";
    for (const tick of niceTicks(replay.t_start, tEnd, 6)) {
      ctx.fillText(format(tick), timeToX(tick), box.bottom + 4);
    }
    ctx.fillText("t [s]", (box.left + box.right) / 2, box.bottom + 15);
  }

  // ---------------------------------------------------------------------------------------------- the clock
  function tick() {
    const t = simTime();
    readout.textContent = t.toFixed(2);
    cursor.style.left = `${canvas.offsetLeft + timeToX(t)}px`;
    window.requestAnimationFrame(tick);
  }

  function applyHash() {
    const params = {};
    for (const part of window.location.hash.replace(/^#/, "").split("&")) {
      if (part) {
        const [key, value] = part.split("=");
        params[decodeURIComponent(key)] = value === undefined ? true : decodeURIComponent(value);
      }
    }
    const t = params.t !== undefined ? Number(params.t) : replay.t_start;
    seek(isFinite(t) ? t : replay.t_start);
    if (params.paused === undefined) {
      animator().play();
    }
  }

  function stayAtTheEnd(a) {
    // meshcat's update rewinds the clip (action.reset()) in the same call whose mixer step finished it; a replay
    // keeps its last frame instead: meshcat's update, with the end handled after the step
    a.update = function () {
      if (!this.playing) {
        return;
      }
      this.mixer.update(this.clock.getDelta());
      this.viewer.set_dirty();
      this.display_progress(this.actions.reduce((latest, action) => Math.max(latest, action.time), 0));
      if (this.actions.length > 0 && this.actions.every((action) => action.paused)) {
        this.pause();
        showClipTime(clipDuration);
      }
    };
  }

  function keepThePausedPose(viewer) {
    // meshcat's static page applies each scene command in its own data-URL fetch callback (the live page: one
    // websocket message each), set_animation first: the animator has its actions, and the page seeks, while the
    // still pose of frame 0 (set_transform of the animated nodes) may still be on its way, more so on a loaded
    // machine. A command that lands while the replay is paused puts the paused pose back at once, in the same
    // task, before anything is drawn; a playing replay writes its next frame anyway.
    const handle = viewer.handle_command.bind(viewer);
    viewer.handle_command = function (command) {
      handle(command);
      const a = animator();
      if (api.ready && a && !a.playing && a.actions.length > 0) {
        showClipTime(clipTime());
      }
    };
  }

  function start() {
    const a = animator();
    if (!a || a.actions.length < replay.n_tracks || a.actions.length === 0) {
      window.setTimeout(start, 20);
      return;
    }
    stayAtTheEnd(a);
    keepThePausedPose(window.viewer);
    applyHash();
    window.addEventListener("hashchange", applyHash);
    api.ready = true;
  }

  let dragging = false;
  let resume = false;
  canvas.addEventListener("mousedown", (event) => {
    const a = animator();
    if (!api.ready) {
      return;
    }
    dragging = true;
    resume = a.playing;
    a.pause();
    seek(xToTime(event.offsetX));
    event.preventDefault();
  });
  window.addEventListener("mousemove", (event) => {
    if (dragging) {
      seek(xToTime(event.clientX - canvas.getBoundingClientRect().left));
    }
  });
  window.addEventListener("mouseup", () => {
    if (dragging && resume) {
      animator().play();
    }
    dragging = false;
  });

  document.addEventListener("keydown", function (event) {
    const a = animator();
    if (!a || !api.ready || event.target.tagName === "INPUT") {
      return;
    }
    if (event.key === " ") {
      if (a.playing) {
        a.pause();
      } else {
        if (clipTime() >= clipDuration - 0.5 / replay.fps) {
          seek(replay.t_start);
        }
        a.play();
      }
      event.preventDefault();
    } else if (event.key === "0") {
      a.pause();
      seek(replay.t_start);
    }
  });

  api.simTime = simTime;
  api.seek = seek;
  api.timeToX = timeToX;
  api.plotBox = plotBox;
  api.clipDuration = clipDuration;
  window.addEventListener("resize", draw);
  draw();
  start();
  window.requestAnimationFrame(tick);
})();
